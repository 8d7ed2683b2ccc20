# The paper's three-link planar arm (docs/controllers.md, "The paper's arm").
# Uniform rods, COM at l_i/2, I_i = m_i l_i^2 / 12 about the COM; vertical plane,
# gravity along -y; a 0.10 kg point payload clutched at the tip, known to the plant
# and unknown to the controller.
name: planar3
description: Three-link planar arm in the vertical plane (paper's arm, 0.10 kg tip payload)
source: docs/controllers.md (our reading of the HIL adaptive-control paper)
convention: planar
gravity: [0.0, -9.81, 0.0]
links:
  - name: link1
    joint: revolute
    length: 0.09
    mass: 0.15
    com: [0.045, 0.0, 0.0]
    inertia: rod
    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}
  - name: link2
    joint: revolute
    length: 0.063
    mass: 0.10
    com: [0.0315, 0.0, 0.0]
    inertia: rod
    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}
  - name: link3
    joint: revolute
    length: 0.115
    mass: 0.28
    com: [0.0575, 0.0, 0.0]
    inertia: rod
    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}
payload: {mass: 0.10, position: tip}
task: [x, y, phi]
kinematics:
  uncertain: [l1, l2, l3]
