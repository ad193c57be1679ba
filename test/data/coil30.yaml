# A coil of 30 revolute joints, Robotics Toolbox's Coil model: equal links
# (a = 1/N m) each twisted by 5*180/N = 30 deg, so that the chain winds
# into a helix. For the 30- and 40-joint tests.
name: coil30
units: {length: m, angle: deg}
joints:
  - {name: joint1, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint2, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint3, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint4, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint5, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint6, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint7, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint8, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint9, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint10, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint11, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint12, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint13, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint14, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint15, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint16, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint17, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint18, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint19, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint20, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint21, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint22, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint23, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint24, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint25, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint26, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint27, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint28, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint29, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
  - {name: joint30, type: revolute, theta: 0, d: 0, a: 0.0333333333, alpha: 30}
