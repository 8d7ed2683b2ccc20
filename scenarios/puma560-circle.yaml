# A 10 cm circle in a vertical plane in front of the PUMA 560 (robots/puma560.yaml) at
# 1 kHz: the position task (m = 3) of a 6-joint arm, so J_hat is 3 x 6 and the controllers
# use its right inverse; the wrist is left to the velocity loop (s -> 0). The tool length
# is the uncertain kinematic parameter. Not from the paper: a 6-DOF arm at a 1 kHz loop.
name: puma560-circle
description: RV/RVS on a PUMA 560, uncertain tool length, 1 kHz
robot: puma560
ts: 0.001
duration: 5.0

trajectory:
  type: circle
  axes: [y, z]
  center: [-0.15005, 0.26494]
  radius: 0.05
  omega: pi
  hold: {x: 0.87155}

initial_state:
  q: ik
  q_guess: [0.0, 0.6, -2.2, 0.0, 0.6, 0.0]
  q_dot: track

estimates:
  a_d: {scale: 0.8}
  a_k: {scale: 1.2}

gains:
  K: [100.0, 80.0, 10.0, 0.06, 0.03, 0.0012]   # ~ 30 x diag M(q0)
  Gamma_d: {inertia: 0.05, mixed: 1.0}
  rv:  {alpha: 10, beta: 0.5, Gamma_k: 100}
  rvs: {alpha: 1.0, Gamma_k: 100, W: [100.0, 100.0, 100.0]}

safety:
  safe_mode: gravity
  cond_max: 1.0e4
  damping: 1.0e-2

stop:
  position_error: 0.1
