# A 6 cm circle in the horizontal plane at 1 kHz for the SCARA (robots/scara4.yaml):
# the position task (m = 3) of a 4-joint arm, so J_hat is 3 x 4 and the controllers use
# its right inverse J^T (J J^T)^-1; the tool roll is left to the velocity loop (s -> 0).
# Not from the paper: it shows the same generated controllers on another arm.
name: scara4-circle
description: RV/RVS on a SCARA, uncertain a1, a2 and tool length, 1 kHz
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

gains:
  K: [40.0, 12.0, 60.0, 0.01]        # ~ 30 x diag M(q0)
  Gamma_d: {inertia: 0.05, mixed: 1.0, friction: 0.2}
  rv:  {alpha: 10, beta: 0.5, Gamma_k: 100}
  rvs: {alpha: 1.0, Gamma_k: 100, W: [100.0, 100.0, 100.0]}

safety:
  safe_mode: gravity
  cond_max: 1.0e4
  damping: 1.0e-2

stop:
  position_error: 0.1
