# A four-axis SCARA (RRPR), standard DH, in the layout of common 0.65 m-reach SCARAs.
# Geometry and inertial values are illustrative (round numbers of the right size for
# an arm of this class), not a vendor's data sheet; the arm exists to exercise a
# prismatic joint, alpha = pi, friction and uncertain link lengths that enter the
# dynamics. Gravity is along -z: joints 1, 2 and 4 turn about vertical axes.
name: scara4
description: Four-axis SCARA (revolute, revolute, prismatic, revolute), position task
source: illustrative parameters, see header comment
convention: dh
gravity: [0.0, 0.0, -9.81]
links:
  - {name: arm1, joint: revolute, a: 0.35, alpha: 0, d: 0.40, mass: 6.0,
     com: [-0.175, 0.0, 0.0], inertia: {xx: 0.01, yy: 0.07, zz: 0.07},
     friction: {viscous: 0.5, coulomb: 0.3},
     limits: {position: [-2.618, 2.618], velocity: 6.0, torque: 40.0}}
  - {name: arm2, joint: revolute, a: 0.30, alpha: pi, d: 0.0, mass: 4.0,
     com: [-0.15, 0.0, 0.0], inertia: {xx: 0.005, yy: 0.035, zz: 0.035},
     friction: {viscous: 0.3, coulomb: 0.2},
     limits: {position: [-2.53, 2.53], velocity: 6.0, torque: 20.0}}
  - {name: quill, joint: prismatic, a: 0.0, alpha: 0, d: 0.0, mass: 1.5,
     com: [0.0, 0.0, -0.1], inertia: {xx: 0.006, yy: 0.006, zz: 0.0005},
     friction: {viscous: 2.0, coulomb: 1.0},
     limits: {position: [0.0, 0.2], velocity: 1.0, torque: 100.0}}
  - {name: tool_roll, joint: revolute, a: 0.0, alpha: 0, d: 0.0, mass: 0.5,
     com: [0.0, 0.0, 0.02], inertia: {xx: 0.0004, yy: 0.0004, zz: 0.0003},
     friction: {viscous: 0.05, coulomb: 0.02},
     limits: {position: [-6.28, 6.28], velocity: 12.0, torque: 2.0}}
tool: {offset: [0.0, 0.0, 0.05]}
task: [x, y, z]
kinematics:
  uncertain: [a1, a2, tool_z]
