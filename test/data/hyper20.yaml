# A hyper-redundant arm of 20 revolute joints, the pattern of Robotics
# Toolbox's Hyper3d: equal links (a = 1/N m), twists alternating +90/-90 deg,
# so that consecutive axes are perpendicular. For the 20- and 30-joint tests.
name: hyper20
units: {length: m, angle: deg}
joints:
  - {name: joint1, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint2, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint3, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint4, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint5, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint6, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint7, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint8, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint9, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint10, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint11, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint12, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint13, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint14, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint15, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint16, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint17, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint18, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
  - {name: joint19, type: revolute, theta: 0, d: 0, a: 0.05, alpha: 90}
  - {name: joint20, type: revolute, theta: 0, d: 0, a: 0.05, alpha: -90}
