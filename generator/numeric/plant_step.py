"""The compiled plant step: RK4 over one control period, as one CasADi C kernel.

A per-step Python plant costs tens of microseconds per derivative; the closed loop
at 200x real time needs the whole period (``SUBSTEPS`` RK4 substeps under a
zero-order-held torque) in C. The forward dynamics is q_ddot = M(q)^-1 (tau - h) from
the numeric Newton-Euler recursion in SX (``casadi_recursion``): M = d tau/d w,
h = tau(q, q_dot, 0) + F(q_dot). The last link's inertia carries the plant option
``payload_delta`` (kg added to the spec's payload at its point), so a scenario can
give the plant another payload without regenerating. CasADi's ``fold`` keeps the
substep loop a C loop instead of unrolling it tenfold.

A second one-step kernel takes Butcher's sixth-order Runge-Kutta step (``BUTCHER6``):
for a smooth plant it is more accurate in steps five times as long as RK4's, so a runner
can take the period in fewer forward-dynamics evaluations (docs/controllers.md, "The
plant").
"""

from __future__ import annotations

from fractions import Fraction as Fr

import casadi as ca
import sympy as sp

from .composite import mass_matrix_crba
from .recursion import joint_transforms_sx, recursion_sx

SUBSTEPS = 10  # docs/controllers.md: RK4 at Ts/10

# Butcher's seven-stage explicit Runge-Kutta method of order 6 (J. C. Butcher, "On
# Runge-Kutta processes of high order", J. Austral. Math. Soc. 4, 1964; the tableau as in
# his "Numerical Methods for Ordinary Differential Equations", 2008, sec. 32): rows of A
# (a_ij, j < i) and the weights b. Exact fractions, so plant.py and the C kernel print
# the same numbers; tests/runner/test_plant_integration.py checks the order conditions
# and the sixth-order convergence.
BUTCHER6_A: tuple[tuple[Fr, ...], ...] = (
    (),
    (Fr(1, 3),),
    (Fr(0), Fr(2, 3)),
    (Fr(1, 12), Fr(1, 3), Fr(-1, 12)),
    (Fr(-1, 16), Fr(9, 8), Fr(-3, 16), Fr(-3, 8)),
    (Fr(0), Fr(9, 8), Fr(-3, 8), Fr(-3, 4), Fr(1, 2)),
    (Fr(9, 44), Fr(-9, 11), Fr(63, 44), Fr(18, 11), Fr(0), Fr(-16, 11)),
)
BUTCHER6_B: tuple[Fr, ...] = (Fr(11, 120), Fr(0), Fr(27, 40), Fr(27, 40), Fr(-4, 15),
                              Fr(-4, 15), Fr(11, 120))


def explicit_rk_step(f, x, h, A, b):
    """x + h sum_i b_i k_i with k_i = f(x_i, d_i), x_i = x + d_i and the stage's increment
    d_i = h sum_{j<i} a_ij k_j (None for a stage with no terms): one step of the explicit
    Runge-Kutta method (A, b), for any scalar type f and x support; zero coefficients add
    no term. f gets the increment too, so a stage can build on the step's start."""
    k = []
    for row in A:
        inc = [float(a) * kj for a, kj in zip(row, k, strict=True) if a != 0]
        d = h * sum(inc[1:], inc[0]) if inc else None
        k.append(f(x if d is None else x + d, d))
    terms = [float(bi) * ki for bi, ki in zip(b, k, strict=True) if bi != 0]
    return x + h * sum(terms[1:], terms[0])


def ldl_solve(M: ca.SX, b: ca.SX, n: int) -> ca.SX:
    """x with M x = b for a symmetric positive definite M, by M = L D L^T (L unit lower
    triangular, D diagonal): n divisions and no square root, against ~n^2/2 + n of the
    QR that CasADi's SX solve expands (the plant's forward dynamics is RK4's inner
    loop, four calls per substep)."""
    L = [[None] * n for _ in range(n)]
    D, inv = [None] * n, [None] * n
    for j in range(n):
        D[j] = M[j, j] - sum((L[j][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))
        inv[j] = 1 / D[j]
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)),
                                     ca.SX(0))) * inv[j]
    y = [None] * n  # L y = b
    for i in range(n):
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))
    x = [None] * n  # D L^T x = y
    for i in reversed(range(n)):
        x[i] = y[i] * inv[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
    return ca.vertcat(*x)


INCREMENT_MAX = 1 / 16  # rad: |dq| up to which the increment series below are exact


def _cos_sin_small(d: ca.SX) -> tuple[ca.SX, ca.SX]:
    """cos d and sin d for |d| <= INCREMENT_MAX by their Taylor series to d^8 and d^9:
    the first terms left out, d^10/10! and d^11/11! (relative to sin d), are below
    3e-19 there, far under a double's rounding."""
    d2 = d * d
    c = 1 + d2 * (-1 / 2 + d2 * (1 / 24 + d2 * (-1 / 720 + d2 * (1 / 40320))))
    s = d * (1 + d2 * (-1 / 6 + d2 * (1 / 120 + d2 * (-1 / 5040 + d2 * (1 / 362880)))))
    return c, s


def _rk6_by_increments(x: ca.SX, h: ca.SX, n: int, forward_dynamics, frames, q_symbols
                       ) -> tuple[ca.SX, ca.SX]:
    """Butcher's sixth-order step (``explicit_rk_step``) with each stage's cos and sin of
    a revolute joint from the step's start by the angle-addition formulas:
    cos(q0 + d) = cos q0 cos d - sin q0 sin d, sin(q0 + d) = sin q0 cos d + cos q0 sin d,
    with the stage's increment d = h sum_j a_ij q_dot_j and cos d, sin d from their
    series (``_cos_sin_small``). So a step calls cos and sin once per joint instead of
    once per joint and stage. Also returns max |d| over stages and joints: the series are
    exact only up to INCREMENT_MAX, so a caller takes the plain step beyond it."""
    c0, s0 = ca.cos(x[:n]), ca.sin(x[:n])
    revolute = [i for i, f in enumerate(frames) if f.revolute]
    increments = []

    def stage(xi: ca.SX, dx: ca.SX | None) -> ca.SX:
        trig = {}
        for i in revolute:
            if dx is None:
                trig[q_symbols[i]] = (c0[i], s0[i])
                continue
            cd, sd = _cos_sin_small(dx[i])
            trig[q_symbols[i]] = (c0[i] * cd - s0[i] * sd, s0[i] * cd + c0[i] * sd)
            increments.append(ca.fabs(dx[i]))
        return ca.vertcat(xi[n:], forward_dynamics(xi[:n], xi[n:], trig))

    x_next = explicit_rk_step(stage, x, h, BUTCHER6_A, BUTCHER6_B)
    biggest = increments[0] if increments else ca.SX(0)
    for d in increments[1:]:
        biggest = ca.fmax(biggest, d)
    return x_next, biggest


def plant_step_functions(name: str, plant, q_symbols: sp.Matrix, friction: ca.Function,
                         fk_true: ca.Function, jacobian: ca.Function, a_k_true,
                         n: int) -> tuple[ca.Function, ...]:
    """``<name>_plant_step(state, tau, ts, payload_delta) -> (state_next, x, x_dot)``,
    and its parts for a loop that picks its own method and substep count:
    ``<name>_plant_substep(state, tau, h, payload_delta) -> state_next`` (one RK4 step
    of h), ``<name>_plant_substep_rk6`` (one step of Butcher's sixth-order method, same
    arguments), ``<name>_plant_substep_rk6_inc`` (the same step with the stages' trig by
    angle addition, and the largest stage increment) and
    ``<name>_plant_sensors(state) -> (x, x_dot)``.

    state = [q; q_dot]; x = f(q; A_K) and x_dot = J(q; A_K) q_dot are the task-space
    sensor readings at state_next, so one call per period serves the whole loop.
    """
    q, q_dot, tau, h = ca.SX.sym("q", n), ca.SX.sym("q_dot", n), ca.SX.sym("tau", n), \
        ca.SX.sym("h")
    dm = ca.SX.sym("payload_delta")
    inertias = list(plant.inertias)
    if plant.payload_unit is not None:
        inertias[-1] = ca.DM(plant.inertias[-1]) + dm * ca.DM(plant.payload_unit)
    def forward_dynamics(q, q_dot, trig=None):
        transforms = joint_transforms_sx(plant.frames, q, q_symbols, trig)
        M = mass_matrix_crba(plant.frames, inertias, q, q_symbols, transforms=transforms)
        bias = recursion_sx(plant.frames, inertias, plant.gravity, q, q_dot, None,
                            ca.SX.zeros(n, 1), q_symbols, transforms=transforms) + \
            friction(q_dot)
        return ldl_solve(M, tau - bias, n)

    fd = ca.Function(f"{name}_forward_dynamics", [q, q_dot, tau, dm],
                     [forward_dynamics(q, q_dot)], {"cse": True})

    x = ca.SX.sym("x", 2 * n)

    def f(x: ca.SX) -> ca.SX:
        return ca.vertcat(x[n:], fd(x[:n], x[n:], tau, dm))

    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    substep = ca.Function(f"{name}_plant_substep", [x, tau, h, dm],
                          [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
                          ["state", "tau", "h", "payload_delta"], ["state_next"], {"cse": True})
    substep6 = ca.Function(f"{name}_plant_substep_rk6", [x, tau, h, dm],
                           [explicit_rk_step(lambda xi, _: f(xi), x, h, BUTCHER6_A,
                                             BUTCHER6_B)],
                           ["state", "tau", "h", "payload_delta"], ["state_next"],
                           {"cse": True})
    substep6_inc = ca.Function(
        f"{name}_plant_substep_rk6_inc", [x, tau, h, dm],
        list(_rk6_by_increments(x, h, n, forward_dynamics, plant.frames, q_symbols)),
        ["state", "tau", "h", "payload_delta"], ["state_next", "max_increment"],
        {"cse": True})
    z = ca.SX.sym("z", 2 * n)
    cs = ca.vertcat(ca.cos(z[:n]), ca.sin(z[:n]))  # the kernels' cs input
    sensors = ca.Function(f"{name}_plant_sensors", [z],
                          [fk_true(z[:n], cs), ca.mtimes(jacobian(z[:n], cs, a_k_true), z[n:])],
                          ["state"], ["x", "x_dot"], {"cse": True})
    X, T, TS, DM = ca.MX.sym("state", 2 * n), ca.MX.sym("tau", n), ca.MX.sym("ts"), \
        ca.MX.sym("payload_delta")
    loop = substep.fold(SUBSTEPS)
    x_next = loop(X, ca.repmat(T, 1, SUBSTEPS), ca.repmat(TS / SUBSTEPS, 1, SUBSTEPS),
                  ca.repmat(DM, 1, SUBSTEPS))
    p, p_dot = sensors(x_next)
    step = ca.Function(f"{name}_plant_step", [X, T, TS, DM], [x_next, p, p_dot],
                       ["state", "tau", "ts", "payload_delta"], ["state_next", "x", "x_dot"])
    return step, substep, substep6, substep6_inc, sensors
