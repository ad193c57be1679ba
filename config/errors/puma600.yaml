# Example kinematic parameter errors for robots/puma600.yaml (units m/deg).
# Made-up but realistic magnitudes, not a real calibration result:
# 0.1-1 mm on d and a, 0.01-0.06 deg on theta and alpha, mixed signs.
# beta (rotation about y, Hayati) is non-zero only on the second entry, the
# link from joint 2's axis to joint 3's axis (alpha2 = 0: the two axes are
# parallel, where classic DH is ill-conditioned); beta is 0 elsewhere.
# robot and fingerprint: the robot these errors belong to (scrpe_ros.model.description.
# robot_fingerprint of config/robots/puma600.yaml); other robots refuse the file.
robot: puma600
fingerprint: fe0b99d0a0cf28ed
errors:
  - {theta: 0.021, d: 0.00042, a: 0.00031, alpha: -0.013, beta: 0}
  - {theta: -0.047, d: 0.00063, a: -0.00088, alpha: 0.034, beta: 0.02}
  - {theta: 0.058, d: -0.00017, a: 0.00055, alpha: -0.026, beta: 0}
  - {theta: -0.012, d: 0.00094, a: -0.00024, alpha: 0.041, beta: 0}
  - {theta: 0.035, d: -0.00036, a: 0.00012, alpha: -0.052, beta: 0}
  - {theta: -0.029, d: 0.00071, a: -0.00048, alpha: 0.018, beta: 0}
