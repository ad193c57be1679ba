# Universal Robots UR5e nominal DH parameters, from UR's published article
# "DH parameters for calculations of kinematics and dynamics" (UR5e row):
#   d1 = 0.1625, a2 = -0.425, a3 = -0.3922, d4 = 0.1333, d5 = 0.0997,
#   d6 = 0.0996 m; alpha = 90, 0, 0, 90, -90, 0 deg; theta offsets 0.
# These are nominal values; each robot's factory calibration differs.
# Joint names as published by ur_robot_driver in JointState.
# Frames: the DH table's base frame is UR's `base` (the controller's base frame),
# which ur_description places at base_link turned 180 deg about z; its last frame
# is `tool0` (the flange, no TCP offset). The node's outputs are labelled `base`:
# compare them with TF in `base`, not `base_link`.
name: ur5e
units: {length: m, angle: deg}
frames: {base: base, tool: tool0}
joints:
  - name: shoulder_pan_joint
    type: revolute
    theta: 0
    d: 0.1625
    a: 0
    alpha: 90
  - name: shoulder_lift_joint
    type: revolute
    theta: 0
    d: 0
    a: -0.425
    alpha: 0
  - name: elbow_joint
    type: revolute
    theta: 0
    d: 0
    a: -0.3922
    alpha: 0
  - name: wrist_1_joint
    type: revolute
    theta: 0
    d: 0.1333
    a: 0
    alpha: 90
  - name: wrist_2_joint
    type: revolute
    theta: 0
    d: 0.0997
    a: 0
    alpha: -90
  - name: wrist_3_joint
    type: revolute
    theta: 0
    d: 0.0996
    a: 0
    alpha: 0
