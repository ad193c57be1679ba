# Kinematic parameter errors for robots/planar3.yaml (units inch/deg), from
# the section-4 sensitivity study of Vira, Gill & Tunstel (1990):
#   Da1 = Da3 = 0.0625 inch, Dtheta1 = Dtheta3 = 0.1 deg,
#   Dbeta_i = 0.05 deg for all three links, Dalpha_i = Dd_i = 0.
# Link 2 is the swept link: Figure 10 sweeps Da2 over 0..1 inch and
# Dtheta2 over 0..1 deg; Da2 = 0.0625 and Dtheta2 = 0.1 are used here as the
# example point.
# robot and fingerprint: the robot these errors belong to (scrpe_ros.model.description.
# robot_fingerprint of config/robots/planar3.yaml); other robots refuse the file.
robot: planar3
fingerprint: 1072aa51d08f7b6d
errors:
  - {theta: 0.1, d: 0, a: 0.0625, alpha: 0, beta: 0.05}
  - {theta: 0.1, d: 0, a: 0.0625, alpha: 0, beta: 0.05}
  - {theta: 0.1, d: 0, a: 0.0625, alpha: 0, beta: 0.05}
