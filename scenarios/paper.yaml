# The paper's run, read consistently (docs/controllers.md: every [R] is a reading of ours).
# Lengths of the paper are in lambda = 0.268/6.1856 = 0.043326 m; time is unchanged.
name: paper
description: RV and RVS tracking a circle with the 0.10 kg payload unknown to the controller
robot: planar3
ts: 0.005          # s, the C2000 loop period
duration: 10.0     # s

trajectory:        # x_d(t) = [c_x + r cos(pi t), c_y + r sin(pi t), pi/2]
  type: circle
  axes: [x, y]
  center: [0.072593, 0.173098]   # m = lambda * (1.6755, 3.9952)
  radius: 0.012998               # m = 0.3 lambda
  omega: pi                      # rad/s
  hold: {phi: pi/2}

initial_state:     # on the path and moving with it
  q: ik
  q_guess: [1.2, -1.7, 2.0]      # picks the q2 < 0 branch: q(0) = [1.24556, -1.69170, 2.01694]
  q_dot: track                   # J^-1 x_dot_d(0)

estimates:
  a_d: {scale: 0.8}              # a_d_hat(0) = 0.8 a_d
  a_k: {scale: [1.2, 0.8, 1.2]}  # a_k_hat(0) = a_k o [1.2, 0.8, 1.2]

gains:
  # [R] K = 30 M(q(0); a_d): "30" read as a 30 1/s velocity-loop bandwidth
  K: [[0.33328, 0.14270, 0.12481],
      [0.14270, 0.08090, 0.05420],
      [0.12481, 0.05420, 0.07671]]
  # [R] one scalar cannot serve kg m^2 and N m entries
  Gamma_d: {inertia: 1.0e-4, gravity: 1.0}
  rv:  {alpha: 10, beta: 0.5, Gamma_k: 300}
  # W = diag(lambda^-2, lambda^-2, 1) applies alpha = 1.5 in the paper's units
  rvs: {alpha: 1.5, Gamma_k: 300, W: [532.7247, 532.7247, 1.0]}
  # comparison point (not in the paper): task-space PD + gravity, no adaptation
  baseline: {Kp: [40.0, 40.0, 0.4], Kd: [2.0, 2.0, 0.02]}

safety:
  safe_mode: gravity   # on a latched NaN/Inf: gravity compensation with the last good a_d_hat
  cond_max: 1.0e4      # bound on cond_1(J_hat) before the damped inverse takes over
  damping: 1.0e-2       # mu of J^T (J J^T + mu^2 I)^-1, in the units of J (~0.1 m)

stop:
  position_error: 0.1  # m: past this the run is reported diverged and stopped
