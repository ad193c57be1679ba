# Planar 3R arm of Vira, Gill & Tunstel (1990), "Symbolic computation of
# robot calibration ...", J. Symbolic Computation 10:509-523, Table 1:
# three revolute joints, all axes parallel (alpha = 0), d = 0,
# a = 20 inch per link, theta offsets 0. Nothing assumed beyond Table 1.
name: planar3
units: {length: inch, angle: deg}
joints:
  - name: joint1
    type: revolute
    theta: 0
    d: 0
    a: 20
    alpha: 0
  - name: joint2
    type: revolute
    theta: 0
    d: 0
    a: 20
    alpha: 0
  - name: joint3
    type: revolute
    theta: 0
    d: 0
    a: 20
    alpha: 0
