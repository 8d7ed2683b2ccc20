# PUMA 560, standard DH, kinematic and inertial data of
#   B. Armstrong, O. Khatib, J. Burdick, "The explicit dynamic model and inertial
#   parameters of the PUMA 560 arm", Proc. IEEE ICRA 1986, pp. 510-518,
# as tabulated (link frames, COM r, inertia about the COM) in P. Corke's Robotics
# Toolbox model `mdl_puma560` (P. Corke, "A robotics toolbox for MATLAB", IEEE RAM
# 3(1), 1996). Rigid-body data only: motor inertia, gearing and friction are left out.
# Link 1: the source gives only the inertia about joint axis 1 (the y axis of frame 1,
# 0.35 kg m^2) and no mass; since link 1 only spins about that axis nothing else of it
# reaches a joint torque, so it is modelled as a thin disk (Ixx = Izz = 0.175) with no
# mass, which keeps the tensor physical (triangle inequality) without changing dynamics.
# Link 3: the published moments (0.066, 0.086, 0.0125) break the triangle inequality
# (0.066 + 0.0125 < 0.086), so no body has them; Izz is raised to 0.020, the smallest
# round value that makes the tensor physical. Sparsity (and so every op count) is unchanged.
# Tool: a 0.10 m gripper along z6 whose length is uncertain to the controller.
name: puma560
description: Unimation PUMA 560, 6 revolute joints, position task
source: Armstrong, Khatib, Burdick (ICRA 1986) via Corke's mdl_puma560
convention: dh
gravity: [0.0, 0.0, -9.81]
links:
  - {name: waist, joint: revolute, a: 0.0, alpha: pi/2, d: 0.0, mass: 0.0,
     com: [0.0, 0.0, 0.0], inertia: {xx: 0.175, yy: 0.35, zz: 0.175},
     limits: {position: [-2.7925, 2.7925]}}
  - {name: shoulder, joint: revolute, a: 0.4318, alpha: 0, d: 0.0, mass: 17.4,
     com: [-0.3638, 0.006, 0.2275], inertia: {xx: 0.13, yy: 0.524, zz: 0.539},
     limits: {position: [-0.7854, 3.9270]}}
  - {name: elbow, joint: revolute, a: 0.0203, alpha: -pi/2, d: 0.15005, mass: 4.8,
     com: [-0.0203, -0.0141, 0.070], inertia: {xx: 0.066, yy: 0.086, zz: 0.020},
     limits: {position: [-3.9270, 0.7854]}}
  - {name: wrist1, joint: revolute, a: 0.0, alpha: pi/2, d: 0.4318, mass: 0.82,
     com: [0.0, 0.019, 0.0], inertia: {xx: 1.8e-3, yy: 1.3e-3, zz: 1.8e-3},
     limits: {position: [-1.9199, 2.9671]}}
  - {name: wrist2, joint: revolute, a: 0.0, alpha: -pi/2, d: 0.0, mass: 0.34,
     com: [0.0, 0.0, 0.0], inertia: {xx: 0.3e-3, yy: 0.4e-3, zz: 0.3e-3},
     limits: {position: [-1.7453, 1.7453]}}
  - {name: wrist3, joint: revolute, a: 0.0, alpha: 0, d: 0.0, mass: 0.09,
     com: [0.0, 0.0, 0.032], inertia: {xx: 0.15e-3, yy: 0.15e-3, zz: 0.04e-3},
     limits: {position: [-4.6426, 4.6426]}}
tool: {offset: [0.0, 0.0, 0.10]}
task: [x, y, z]
kinematics:
  uncertain: [tool_z]
