# A 10 cm circle in a vertical plane in front of a UR5 whose tool holds its orientation:
# the full pose task (m = 6: x, y, z and the tool's rotation vector rx, ry, rz), so
# J_hat is 6 x 6 and RV, RVS and the baseline control position and orientation alike.
# The arm is the UR5 of example-robot-data (PyPI), read from its URDF (docs/pose.md):
#   codegen ur5_robot.urdf --base base_link --tip tool0 --task x,y,z,rx,ry,rz \
#           --uncertain o2_y,o3_z --name ur5
# Two link lengths are uncertain, the payload (1.5 kg more than the controller knows)
# and every dynamic parameter are estimated; every gain comes from the model
# (gains: auto). The held orientation is the tool0 frame's at q_guess (the --tip frame,
# as Pinocchio and MoveIt give it), about 152 degrees from the base frame's.
name: ur5-pose
description: RV/RVS on a UR5 from its URDF, pose task (tool orientation held), 500 Hz
robot: ur5
ts: 0.002
duration: 6.0

trajectory:
  type: circle
  axes: [x, z]
  center: [0.52449, 0.23788]
  radius: 0.05
  omega: pi
  hold: {y: 0.30771, rx: 1.01023, ry: 1.64773, rz: 1.81559}
  # a slowly turning tool instead: R_d(t) = exp(0.3 t [a]x) R_d(0), a = joint 6's axis
  # spin: {axis: [0.78333, 0.62161, 0.0], rate: 0.3}

initial_state:
  q: ik
  q_guess: [0.3, -1.2, 1.6, -0.4, 1.2, 0.2]
  q_dot: track

estimates:
  a_d: {scale: 0.8}
  a_k: {scale: [1.2, 0.8]}

gains: auto

plant:
  payload: 2.0

stop:
  position_error: 0.1
