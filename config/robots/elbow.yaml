# Generic 6R elbow manipulator with spherical wrist, DH structure from
# Spong, Hutchinson & Vidyasagar, "Robot Modeling and Control" (2006),
# sec. 3.3, elbow manipulator + spherical wrist table:
#   link: a,  alpha, d,  theta
#   1:    0,  90,    d1, q1
#   2:    a2, 0,     0,  q2
#   3:    a3, 0,     0,  q3
#   4:    0,  -90,   0,  q4
#   5:    0,  90,    0,  q5
#   6:    0,  0,     d6, q6
# The book gives no numbers; the lengths are ASSUMED: d1 = 0.5 m,
# a2 = 0.4 m, a3 = 0.4 m, d6 = 0.1 m. Theta offsets 0.
# (The PUMA-like variant alpha3 = 90, a3 = 0, d4 = 0.4 is not used here.)
name: elbow
units: {length: m, angle: deg}
joints:
  - name: joint1
    type: revolute
    theta: 0
    d: 0.5
    a: 0
    alpha: 90
  - name: joint2
    type: revolute
    theta: 0
    d: 0
    a: 0.4
    alpha: 0
  - name: joint3
    type: revolute
    theta: 0
    d: 0
    a: 0.4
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
    d: 0.1
    a: 0
    alpha: 0
