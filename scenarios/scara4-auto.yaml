# A 6 cm circle in the horizontal plane at 1 kHz for the SCARA (robots/scara4.yaml):
# the position task (m = 3) of a 4-joint arm, so J_hat is 3 x 4 and the controllers use
# its right inverse J^T (J J^T)^-1; the tool roll is left to the velocity loop (s -> 0).
# The gains are not tuned by hand: `gains: auto` derives each one from the model
# (docs/controllers.md, "Gains that carry over"); `hil-run tune` shows them.
name: scara4-auto
description: "scara4-circle with every gain derived from the model (gains: auto)"
robot: scara4
ts: 0.001
duration: 5.0

trajectory:
  type: circle
  axes: [x, y]
  center: [0.44, 0.38]
  radius: 0.03
  omega: pi
  hold: {z: 0.25}

initial_state:
  q: ik
  q_guess: [0.3, 0.9, 0.1, 0.0]
  q_dot: track

estimates:
  a_d: {scale: 0.8}
  a_k: {scale: [1.1, 0.9, 1.2]}

gains: auto

safety:
  safe_mode: gravity
  cond_max: 1.0e4
  damping: 1.0e-2

stop:
  position_error: 0.1
