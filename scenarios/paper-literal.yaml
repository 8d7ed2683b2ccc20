# The paper's gains exactly as printed (K = 30, Gamma_d = 200, no task weight W), on the
# same trajectory and estimates as scenarios/paper.yaml. docs/controllers.md explains why
# K Ts / M33 ~ 60 makes the 5 ms loop diverge: the runner must detect it and stop cleanly.
name: paper-literal
description: printed gains K = 30, Gamma_d = 200 (expected to diverge)
robot: planar3
ts: 0.005
duration: 10.0

trajectory:
  type: circle
  axes: [x, y]
  center: [0.072593, 0.173098]
  radius: 0.012998
  omega: pi
  hold: {phi: pi/2}

initial_state:
  q: ik
  q_guess: [1.2, -1.7, 2.0]
  q_dot: track

estimates:
  a_d: {scale: 0.8}
  a_k: {scale: [1.2, 0.8, 1.2]}

gains:
  K: 30
  Gamma_d: 200
  rv:  {alpha: 10, beta: 0.5, Gamma_k: 300}
  rvs: {alpha: 1.5, Gamma_k: 300}

safety:
  safe_mode: gravity
  cond_max: 1.0e4
  damping: 1.0e-2       # mu of J^T (J J^T + mu^2 I)^-1, in the units of J (~0.1 m)

stop:
  position_error: 0.1
