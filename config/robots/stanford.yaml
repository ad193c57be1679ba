# Stanford (Scheinman) arm, R R P R R R, standard DH as in Corke's Robotics
# Toolbox for MATLAB, models/mdl_stanford.m (kinematics from Stanford AIM-177,
# Fig. 2.3; cf. Paul 1981, "Robot Manipulators", Table 2.2):
#   alpha = -90, 90, 0, -90, 90, 0 deg; a = 0 for all links;
#   d1 = 0.412 m, d2 = 0.154 m, d6 = 0.263 m; joint 3 prismatic (d offset 0).
# Joint 3's fixed angle theta = -90 deg is taken from mdl_stanford
# (Paul's Table 2.2 lists 0 there); all other theta offsets 0.
name: stanford
units: {length: m, angle: deg}
joints:
  - name: joint1
    type: revolute
    theta: 0
    d: 0.412
    a: 0
    alpha: -90
  - name: joint2
    type: revolute
    theta: 0
    d: 0.154
    a: 0
    alpha: 90
  - name: joint3
    type: prismatic
    theta: -90
    d: 0
    a: 0
    alpha: 0
  - name: joint4
    type: revolute
    theta: 0
    d: 0
    a: 0
    alpha: -90
  - name: joint5
    type: revolute
    theta: 0
    d: 0
    a: 0
    alpha: 90
  - name: joint6
    type: revolute
    theta: 0
    d: 0.263
    a: 0
    alpha: 0
