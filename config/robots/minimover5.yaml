# Microbot Minimover-5 (5R: waist, shoulder, elbow, wrist pitch, wrist roll),
# classic DH in the form used for the Minimover-5 textbook example/exercise
# (Craig, "Introduction to Robotics"; Fu, Gonzalez & Lee, "Robotics").
# ASSUMED (not checked against a printed table): d1 = 7.68 in (base height),
# a2 = a3 = 7.0 in (upper arm, forearm), d5 = 3.8 in (wrist to tool point),
# alpha1 = -90, alpha4 = -90, other alphas 0, all theta offsets 0 (so the
# zero pose is the textbook's, not necessarily the controller's home pose).
name: minimover5
units: {length: inch, angle: deg}
joints:
  - name: joint1
    type: revolute
    theta: 0
    d: 7.68
    a: 0
    alpha: -90
  - name: joint2
    type: revolute
    theta: 0
    d: 0
    a: 7.0
    alpha: 0
  - name: joint3
    type: revolute
    theta: 0
    d: 0
    a: 7.0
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
    d: 3.8
    a: 0
    alpha: 0
