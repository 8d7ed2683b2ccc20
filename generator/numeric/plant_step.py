"""The compiled plant's parts: the forward dynamics as one CasADi C kernel, and the
explicit Runge-Kutta methods a generated C stage loop (templates/plant_step_rk.c.j2)
takes over it.

A per-step Python plant costs tens of microseconds per derivative; the closed loop at
hundreds of times real time needs the whole period in C. The forward dynamics is
q_ddot = M(q)^-1 (tau - h) from the numeric recursions in SX: M by the composite-rigid-
body algorithm, h = tau(q, q_dot, 0) + F(q_dot) by Newton-Euler, on shared joint
transforms, solved by LDL^T. The kernel takes cos and sin of q as an input, so a stage
loop can get them by angle addition from the step's start (``cos_sin_small``) instead of
calling libm at every stage. The last link's inertia carries the plant option
``payload_delta`` (kg added to the spec's payload at its point), so a scenario can give
the plant another payload without regenerating.

Why a C stage loop rather than each method as one CasADi expression: the expression
inlines the forward dynamics once per stage (seven times for the sixth-order method) and
a compiler then spends ten seconds on a 6-DOF arm's file; the loop calls one kernel and
runs as fast (measured: docs/controllers.md, "The plant").
"""

from __future__ import annotations

from fractions import Fraction as Fr

import casadi as ca
import sympy as sp

from .composite import mass_matrix_crba
from .recursion import joint_transforms_sx, recursion_sx

SUBSTEPS = 10  # the one-call plant_step kernel: RK4 at Ts/10 (docs/controllers.md)




def ldl_solve(M: ca.SX, b: ca.SX, n: int) -> ca.SX:
    """x with M x = b for a symmetric positive definite M, by M = L D L^T (L unit lower
    triangular, D diagonal): divisions by its n pivots and no square root, against the
    ~n^2/2 + n of the QR that CasADi's SX solve expands. E_jk = L_jk D_k is formed once
    and shared by every row below j (PUMA: 65 products instead of 100)."""
    L = [[None] * n for _ in range(n)]
    E = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        D[j] = M[j, j] - sum((L[j][k] * E[j][k] for k in range(j)), ca.SX(0))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * E[j][k] for k in range(j)), ca.SX(0))) / D[j]
            E[i][j] = L[i][j] * D[j]
    y = [None] * n  # L y = b
    for i in range(n):
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))
    x = [None] * n  # D L^T x = y
    for i in reversed(range(n)):
        x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
    return ca.vertcat(*x)


# cos(q0 + d) = cos q0 cos d - sin q0 sin d (and sin likewise) with cos d, sin d by their
# Taylor series while |d| <= INCREMENT_MAX: the first terms left out, d^10/10! and
# d^11/11! (relative to sin d), are below 3e-19 there, far under a double's rounding
INCREMENT_MAX = 1 / 16  # rad
COS_TAYLOR = (Fr(1), Fr(-1, 2), Fr(1, 24), Fr(-1, 720), Fr(1, 40320))  # in d^2
SIN_TAYLOR = (Fr(1), Fr(-1, 6), Fr(1, 120), Fr(-1, 5040), Fr(1, 362880))  # d times, in d^2


def horner(coefficients, z):
    """c0 + z (c1 + z (c2 + ...)) in floats: the evaluation order the C prints."""
    acc = float(coefficients[-1])
    for c in reversed(coefficients[:-1]):
        acc = float(c) + z * acc
    return acc


def cos_sin_small(d):
    """cos d and sin d for |d| <= INCREMENT_MAX by their series (floats or numpy)."""
    d2 = d * d
    return horner(COS_TAYLOR, d2), d * horner(SIN_TAYLOR, d2)


def plant_functions(name: str, plant, q_symbols: sp.Matrix, friction: ca.Function,
                    fk_true: ca.Function, jacobian: ca.Function, a_k_true,
                    n: int) -> tuple[ca.Function, ca.Function]:
    """``<name>_plant_forward_dynamics(q, cs, q_dot, tau, payload_delta) -> q_ddot`` with
    cs = [cos q; sin q] (read for the revolute joints; a prismatic joint's entries are
    unused), and ``<name>_plant_sensors(state) -> (x, x_dot)``: x = f(q; A_K) and
    x_dot = J(q; A_K) q_dot, the task-space readings of state = [q; q_dot]."""
    q, q_dot, tau = ca.SX.sym("q", n), ca.SX.sym("q_dot", n), ca.SX.sym("tau", n)
    cs, dm = ca.SX.sym("cs", 2 * n), ca.SX.sym("payload_delta")
    inertias = list(plant.inertias)
    if plant.payload_unit is not None:
        inertias[-1] = ca.DM(plant.inertias[-1]) + dm * ca.DM(plant.payload_unit)
    trig = {q_symbols[i]: (cs[i], cs[n + i]) for i, f in enumerate(plant.frames)
            if f.revolute}
    transforms = joint_transforms_sx(plant.frames, q, q_symbols, trig)
    M = mass_matrix_crba(plant.frames, inertias, q, q_symbols, transforms=transforms)
    bias = recursion_sx(plant.frames, inertias, plant.gravity, q, q_dot, None,
                        ca.SX.zeros(n, 1), q_symbols, transforms=transforms) + friction(q_dot)
    fd = ca.Function(f"{name}_plant_forward_dynamics", [q, cs, q_dot, tau, dm],
                     [ldl_solve(M, tau - bias, n)],
                     ["q", "cs", "q_dot", "tau", "payload_delta"], ["q_ddot"], {"cse": True})
    z = ca.SX.sym("z", 2 * n)
    zcs = ca.vertcat(ca.cos(z[:n]), ca.sin(z[:n]))  # the kernels' cs input
    sensors = ca.Function(f"{name}_plant_sensors", [z],
                          [fk_true(z[:n], zcs), ca.mtimes(jacobian(z[:n], zcs, a_k_true),
                                                          z[n:])],
                          ["state"], ["x", "x_dot"], {"cse": True})
    return fd, sensors


# explicit Runge-Kutta steps stay stable for h |lambda| up to about 2.8 (RK4) on the
# negative real axis; a step of at most STIFF_STEP / lambda_max also resolves the decay
STIFF_STEP = 2.0
STIFF_POSES = 64


def stiff_max_step(fd: ca.Function, n: int, limits: list, seed: int = 0) -> float | None:
    """The longest explicit step the plant's friction allows: STIFF_STEP over the
    fastest decay of the velocities, the largest eigenvalue of M(q)^-1 dF/dq_dot at
    q_dot = 0 over the zero pose and STIFF_POSES poses within the position limits (a
    wrist's viscous friction over a small inertia: the xArm7's joint 7 decays at about
    2e4 1/s, and RK4 in 0.25 ms steps blew up in two periods). dF/dq_dot by automatic
    differentiation: sign(q_dot) contributes 0, a smooth Coulomb its slope. None: no
    friction, no limit."""
    import numpy as np

    q, q_dot = ca.SX.sym("q", n), ca.SX.sym("q_dot", n)
    cs = ca.vertcat(ca.cos(q), ca.sin(q))
    jac = ca.Function("dqdd_dqd", [q, q_dot], [ca.jacobian(
        fd(q, cs, q_dot, ca.SX.zeros(n), 0), q_dot)])
    fastest = 0.0
    for pose in _poses(n, limits, seed):
        A = np.array(jac(pose, np.zeros(n)), dtype=float)
        if np.all(np.isfinite(A)):
            fastest = max(fastest, float(np.max(-np.linalg.eigvals(A).real, initial=0.0)))
    return STIFF_STEP / fastest if fastest > 0 else None


def _poses(n: int, limits: list, seed: int = 0) -> list:
    """The zero pose and STIFF_POSES poses drawn within the position limits."""
    import numpy as np

    rng = np.random.default_rng(seed)
    lo = np.array([lim[0] if lim else -np.pi for lim in limits], dtype=float)
    hi = np.array([lim[1] if lim else np.pi for lim in limits], dtype=float)
    return [np.zeros(n)] + [rng.uniform(lo, hi) for _ in range(STIFF_POSES)]


def coulomb_jumps(fd: ca.Function, n: int, limits: list, h: float) -> list[float]:
    """Per joint, the most its speed changes in one explicit step of ``h`` from rest by
    its Coulomb friction alone: h times half the jump of q_ddot_j across q_dot_j = 0
    (c_j (M^-1)_jj), the largest over the poses of ``stiff_max_step``. Where it is not
    small against the joint's speeds, an explicit Runge-Kutta step cannot hold the joint
    at rest: sign(q_dot) flips within the stages and the step settles at a spurious
    speed of about this size (the TIAGo's arm_7_joint, 1 N m over 4e-6 kg m^2 at a
    7.9 us step: a wrist spinning at 1.98 rad/s under no torque)."""
    import numpy as np

    poses = np.array(_poses(n, limits)).T  # (n, P)
    P = poses.shape[1]
    # every (pose, joint, side) in one mapped call: column (p, j, side) at p * 2n + 2j + side
    q = np.repeat(poses, 2 * n, axis=1)
    q_dot = np.zeros((n, P * 2 * n))
    for j in range(n):
        q_dot[j, 2 * j::2 * n] = 1e-9
        q_dot[j, 2 * j + 1::2 * n] = -1e-9
    cs = np.vstack([np.cos(q), np.sin(q)])
    q_ddot = np.array(fd.map(P * 2 * n)(q, cs, q_dot, np.zeros_like(q_dot), 0.0), dtype=float)
    out = np.zeros(n)
    for j in range(n):
        up, down = q_ddot[j, 2 * j::2 * n], q_ddot[j, 2 * j + 1::2 * n]
        ok = np.isfinite(up) & np.isfinite(down)
        out[j] = float(np.max(h * 0.5 * (down - up)[ok], initial=0.0))
    return [float(v) for v in out]
