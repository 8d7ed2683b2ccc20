# An excitation for identification about paper's start pose, written by hil-run excite
# (the base parameters' condition: inf on paper's circle, 69.3 here)
name: planar3-excite
description: identification excitation about paper's start (5 harmonics of 0.1 Hz, criterion cond)
robot: planar3
ts: 0.005          # s, the C2000 loop period
duration: 20.0   # s: 2 periods

trajectory:   # q_d(t) = center + sum_k sine_k sin(k w t) + cosine_k cos(k w t), x_d = fk(q_d)
  type: fourier
  period: 10.0
  center: [1.1877119525350983, -1.714811233770891, 0.42798517239876505]
  sine:
    - [0.34901207488415137, -0.17274028982362452, -0.37571556659216987, 0.10857341200525875, 0.13786431130371443]
    - [-0.06063080082957301, -0.08619913230814281, -0.13712121242716235, -0.2852756887623931, 0.35709909155538366]
    - [-0.12315413511650504, -0.09079926841832436, 0.07838917221769909, 0.3049573369306759, -0.2300488384845294]
  cosine:
    - [0.06940365410776471, 0.3267754652475165, -0.22259044931125166, -0.34805927881285054, 0.2478302795883617]
    - [-0.08267230765159211, -0.10419981013350346, -0.07502957953536747, -0.05776613878005571, 0.08395983937939219]
    - [0.3574562265934959, 0.2417073286587596, 0.31118705301003746, 0.8096803457614128, -0.6831941820200589]

initial_state:   # on q_d(0), moving with it
  q: ik
  q_dot: track

estimates:
  a_d: {scale: 0.8}              # a_d_hat(0) = 0.8 a_d
  a_k: {scale: [1.2, 0.8, 1.2]}  # a_k_hat(0) = a_k o [1.2, 0.8, 1.2]

gains:   # written by hil-run tune from the model (docs/controllers.md)
  rv:
    alpha: 10.0
    beta: 0.5
    K: [[0.33328, 0.1427, 0.12481], [0.1427, 0.0809, 0.0542], [0.12481, 0.0542, 0.07671]]
    Gamma_k: [300.0, 300.0, 300.0]
    Gamma_d: [0.0001, 0.0001, 0.0001, 0.0001, 0.0001, 0.0001, 1.0, 1.0, 1.0]
  rvs:
    alpha: 1.5
    K: [[0.33328, 0.1427, 0.12481], [0.1427, 0.0809, 0.0542], [0.12481, 0.0542, 0.07671]]
    Gamma_k: [300.0, 300.0, 300.0]
    Gamma_d: [0.0001, 0.0001, 0.0001, 0.0001, 0.0001, 0.0001, 1.0, 1.0, 1.0]
    W: [532.7247, 532.7247, 1.0]
  baseline:
    K: [[0.33328, 0.1427, 0.12481], [0.1427, 0.0809, 0.0542], [0.12481, 0.0542, 0.07671]]
    Kp: [40.0, 40.0, 0.4]
    Kd: [2.0, 2.0, 0.02]

safety:
  safe_mode: gravity   # on a latched NaN/Inf: gravity compensation with the last good a_d_hat
  cond_max: 1.0e4      # bound on cond_1(J_hat) before the damped inverse takes over
  damping: 1.0e-2       # mu of J^T (J J^T + mu^2 I)^-1, in the units of J (~0.1 m)

stop:
  position_error: 0.1  # m: past this the run is reported diverged and stopped
