# "PUMA 600" of the calibration paper. No DH table for the PUMA 600 has been
# published, so the PUMA 560's standard (distal) DH table is used, as in
# Paul & Zhang (1986) and Corke's Robotics Toolbox mdl_puma560:
#   alpha = 90, 0, -90, 90, -90, 0 deg
#   a = 0, 0.4318, 0.0203, 0, 0, 0 m
#   d = 0, 0, 0.15005, 0.4318, 0, 0 m
# Theta offsets 0.
name: puma600
units: {length: m, angle: deg}
joints:
  - name: joint1
    type: revolute
    theta: 0
    d: 0
    a: 0
    alpha: 90
  - name: joint2
    type: revolute
    theta: 0
    d: 0
    a: 0.4318
    alpha: 0
  - name: joint3
    type: revolute
    theta: 0
    d: 0.15005
    a: 0.0203
    alpha: -90
  - name: joint4
    type: revolute
    theta: 0
    d: 0.4318
    a: 0
    alpha: 90
  - name: joint5
    type: revolute
    theta: 0
    d: 0
    a: 0
    alpha: -90
  - name: joint6
    type: revolute
    theta: 0
    d: 0
    a: 0
    alpha: 0
