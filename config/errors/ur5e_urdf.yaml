# Example kinematic parameter errors for the chain base_link -> tool0 of
# config/urdf/ur5e.urdf as `scrpe import-urdf` imports it (units m/rad: an imported
# chain is in m and rad; config/robots/ur5e.yaml is in m/deg and refuses this file).
# Made-up but realistic magnitudes, not a real calibration result: 0.1-0.6 mm on d
# and a, 0.1-0.6 mrad on theta, alpha and beta (beta on links 2 and 3, between the
# parallel axes 2-3-4), a base 1 mm / 1 mrad off and a tool 0.5 mm off along z.
robot: ur5e
fingerprint: ee5577284af73a9c
units: {length: m, angle: rad}
errors:
  - {theta: 0.00031, d: 0.00042, a: 0.00015, alpha: -0.00022}
  - {theta: -0.00047, d: 0.00018, a: -0.00058, alpha: 0.00034, beta: 0.00021}
  - {theta: 0.00026, d: -0.00017, a: 0.00055, alpha: -0.00013, beta: -0.00016}
  - {theta: -0.00012, d: 0.00039, a: -0.00024, alpha: 0.00041}
  - {theta: 0.00035, d: -0.00036, a: 0.00012, alpha: -0.00052}
  - {}
base_error: {x: 0.001, y: -0.0004, rz: 0.001}
tool_error: {z: -0.0005}
