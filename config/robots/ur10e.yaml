# Universal Robots UR10e nominal DH parameters, from UR's published article
# "DH parameters for calculations of kinematics and dynamics" (UR10e row):
#   d1 = 0.1807, a2 = -0.6127, a3 = -0.57155, d4 = 0.17415, d5 = 0.11985,
#   d6 = 0.11655 m; alpha = 90, 0, 0, 90, -90, 0 deg; theta offsets 0.
# These are nominal values; each robot's factory calibration differs.
# Joint names as published by ur_robot_driver in JointState.
# Frames: the DH table's base frame is UR's `base` (the controller's base frame),
# which ur_description places at base_link turned 180 deg about z; its last frame
# is `tool0` (the flange, no TCP offset). The node's outputs are labelled `base`:
# compare them with TF in `base`, not `base_link`.
name: ur10e
units: {length: m, angle: deg}
frames: {base: base, tool: tool0}
joints:
  - name: shoulder_pan_joint
    type: revolute
    theta: 0
    d: 0.1807
    a: 0
    alpha: 90
  - name: shoulder_lift_joint
    type: revolute
    theta: 0
    d: 0
    a: -0.6127
    alpha: 0
  - name: elbow_joint
    type: revolute
    theta: 0
    d: 0
    a: -0.57155
    alpha: 0
  - name: wrist_1_joint
    type: revolute
    theta: 0
    d: 0.17415
    a: 0
    alpha: 90
  - name: wrist_2_joint
    type: revolute
    theta: 0
    d: 0.11985
    a: 0
    alpha: -90
  - name: wrist_3_joint
    type: revolute
    theta: 0
    d: 0.11655
    a: 0
    alpha: 0
