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

from dataclasses import dataclass
from fractions import Fraction as Fr

import casadi as ca
import sympy as sp

from .composite import mass_matrix_crba
from .recursion import joint_transforms_sx, recursion_sx

SUBSTEPS = 10  # the one-call plant_step kernel: RK4 at Ts/10 (docs/controllers.md)


@dataclass(frozen=True)
class Method:
    """An explicit Runge-Kutta method of the plant: its order, the manifest part and C
    function suffix it is emitted as, its tableau and where the tableau comes from."""

    order: int
    part: str
    A: tuple[tuple[Fr, ...], ...]
    b: tuple[Fr, ...]
    source: str

    @property
    def stages(self) -> int:
        return len(self.b)


RK4 = Method(4, "substep", ((), (Fr(1, 2),), (Fr(0), Fr(1, 2)), (Fr(0), Fr(0), Fr(1))),
             (Fr(1, 6), Fr(1, 3), Fr(1, 3), Fr(1, 6)), "the classical fourth-order method")

# Dormand and Prince's order-5 solution (J. R. Dormand, P. J. Prince, "A family of
# embedded Runge-Kutta formulae", J. Comput. Appl. Math. 6, 1980), without its seventh,
# error-estimating stage: six forward dynamics per step, the fewest an order-5 method
# can have
DORMAND_PRINCE5 = Method(
    5, "substep_rk5",
    ((), (Fr(1, 5),), (Fr(3, 40), Fr(9, 40)), (Fr(44, 45), Fr(-56, 15), Fr(32, 9)),
     (Fr(19372, 6561), Fr(-25360, 2187), Fr(64448, 6561), Fr(-212, 729)),
     (Fr(9017, 3168), Fr(-355, 33), Fr(46732, 5247), Fr(49, 176), Fr(-5103, 18656))),
    (Fr(35, 384), Fr(0), Fr(500, 1113), Fr(125, 192), Fr(-2187, 6784), Fr(11, 84)),
    "Dormand and Prince's fifth-order solution (1980)")

# Butcher's seven-stage method of order 6 (J. C. Butcher, "On Runge-Kutta processes of
# high order", J. Austral. Math. Soc. 4, 1964; the tableau as in his "Numerical Methods
# for Ordinary Differential Equations", 2008, sec. 32)
BUTCHER6 = Method(
    6, "substep_rk6",
    ((), (Fr(1, 3),), (Fr(0), Fr(2, 3)), (Fr(1, 12), Fr(1, 3), Fr(-1, 12)),
     (Fr(-1, 16), Fr(9, 8), Fr(-3, 16), Fr(-3, 8)),
     (Fr(0), Fr(9, 8), Fr(-3, 8), Fr(-3, 4), Fr(1, 2)),
     (Fr(9, 44), Fr(-9, 11), Fr(63, 44), Fr(18, 11), Fr(0), Fr(-16, 11))),
    (Fr(11, 120), Fr(0), Fr(27, 40), Fr(27, 40), Fr(-4, 15), Fr(-4, 15), Fr(11, 120)),
    "Butcher's sixth-order method (1964)")

METHODS: tuple[Method, ...] = (RK4, DORMAND_PRINCE5, BUTCHER6)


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
