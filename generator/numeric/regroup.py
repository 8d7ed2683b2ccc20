"""Regrouped link inertias for the plant's numeric recursion: the same tau, fewer ops.

tau = Y_full(q, ...) pi depends on the standard parameters pi only through the base
parameters a_d = B pi (base_parameters: Y_full pi = Y_d a_d for every pi whose
known-zero entries are zero). So any pi' with B pi' = B pi, supported where pi may be
nonzero, gives the plant's tau exactly, and a pi' with only p nonzero entries (p =
len(a_d), 21 of 60 on the PUMA) makes the recursion cheaper: zero inertia entries fold
away in CasADi. This is the numeric counterpart of computing inverse dynamics in base
parameters (Khalil's regrouping, as in OpenSYMORO).

Which p entries: greedy independent columns of B in a fixed order, tried for the
natural order and a few seeded shuffles, keeping the one whose inverse dynamics has the
fewest operations, or the natural order improved by swapping one entry at a time. The
values come from SymPy's own arithmetic (no BLAS), so the emitted constants are the same
on every machine.
"""

from __future__ import annotations

import random
from collections.abc import Callable

import casadi as ca
import numpy as np
import symengine as se
import sympy as sp
from sympy.polys.matrices import DomainMatrix
from sympy.polys.polyerrors import CoercionFailed

from ..spatial import NUMPY, spatial_inertia
from ..symbolic.dynamics import standard_symbols
from ..symbolic.engine import ToEngine, ToSympy
from ..symbolic.truth import Truth
from .casadi_bridge import operation_counts
from .recursion import forward_sx, recursion_sx

TRIALS = 6
MAX_SWAPS = 200  # evaluations of the local search (deterministic, not timed)
SEARCH_EVALUATIONS = TRIALS + 1 + MAX_SWAPS  # at most, for a progress bar


def _inertias(pi: np.ndarray, n: int) -> list[np.ndarray]:
    # the entries of newton_euler.spatial_inertia (no arithmetic but negation and
    # products with 1 and 0) without SymPy Floats for every candidate; SymPy has no -0.0
    return [spatial_inertia(NUMPY, [float(x) for x in pi[10 * j:10 * j + 10]]) + 0.0
            for j in range(n)]


class _InverseDynamicsCost:
    """(mul + add, mul) of the inverse dynamics in given inertias: fewer operations,
    then fewer products. The joint transforms are built once for every evaluation."""

    def __init__(self, plant, q_sym: sp.Matrix, n: int,
                 advance: Callable[[], None] | None = None):
        self.plant, self.advance = plant, advance
        self.q, self.qd, self.w = (ca.SX.sym(s, n) for s in ("q", "qd", "w"))
        self.forward = forward_sx(plant.frames, plant.gravity, self.q, self.qd, None, self.w,
                                  q_sym)
        self.q_sym = q_sym

    def __call__(self, inertias: list[np.ndarray]) -> tuple[int, int]:
        p = self.plant
        tau = recursion_sx(p.frames, inertias, p.gravity, self.q, self.qd, None, self.w,
                           self.q_sym, forward=self.forward)
        ops = operation_counts(ca.Function("tau", [self.q, self.qd, self.w], [tau],
                                           {"cse": True}))
        if self.advance:
            self.advance()
        return ops["mul"] + ops["add"], ops["mul"]


def _candidate(B: np.ndarray, cols: list[int], a: np.ndarray, size: int) -> np.ndarray:
    """pi' supported on ``cols`` with B pi' = a, for costing a choice of columns.

    Rounded to 12 significant digits and snapped to zero below 1e-12 of the largest:
    BLAS kernels differ from machine to machine in the last bits of a least-squares
    solve, and the cost of a choice hangs on exact zeros and exact equalities (Ixx' =
    Iyy' folds a rotation's terms away), so without the rounding two machines chose
    different columns and printed different (equivalent) C."""
    x = np.zeros(size)
    x[cols] = np.linalg.lstsq(B[:, cols], a, rcond=None)[0]
    x[np.abs(x) < 1e-12 * max(1.0, np.abs(x).max())] = 0.0
    nonzero = x != 0.0
    digits = 11 - np.floor(np.log10(np.abs(x[nonzero])))
    x[nonzero] = [round(float(v), int(d)) for v, d in zip(x[nonzero], digits, strict=True)]
    return x


def _greedy(B: np.ndarray, order: list[int], rank: int) -> list[int]:
    cols: list[int] = []
    for c in order:
        trial = cols + [c]
        if np.linalg.matrix_rank(B[:, trial], tol=1e-9 * max(1.0, np.abs(B).max())) == \
                len(trial):
            cols = trial
            if len(cols) == rank:
                break
    return cols


def _local_search(B, a, allowed, rank, cols, cost, cost_of, n):
    evals, improved = 0, True
    tol = 1e-9 * max(1.0, np.abs(B).max())
    while improved and evals < MAX_SWAPS:
        improved = False
        for i in range(len(cols)):
            for c in allowed:
                if c in cols or evals >= MAX_SWAPS:
                    continue
                trial = cols[:i] + [c] + cols[i + 1:]
                if np.linalg.matrix_rank(B[:, trial], tol=tol) < rank:
                    continue
                x = _candidate(B, trial, a, 10 * n)
                evals += 1
                c_cost = cost_of(_inertias(x, n))
                if c_cost < cost:
                    cols, cost, improved = trial, c_cost, True
    return cols, cost


def _solve_exact(A: sp.Matrix, B: sp.Matrix, pi: np.ndarray) -> sp.Matrix:
    """x with A x = B pi: in exact rationals when A and B are rational (the doubles of pi
    are exact binary fractions), else (an irrational coefficient: sqrt(g . g) of a tilted
    gravity) by SymPy's LU in 30-digit floats."""
    QQ = sp.QQ
    try:
        A_q = DomainMatrix.from_Matrix(A).convert_to(QQ)
        B_q = DomainMatrix.from_Matrix(B).convert_to(QQ)
    except CoercionFailed:
        return A.LUsolve(B * sp.Matrix([sp.Float(float(x), 30) for x in pi]))
    pi_q = DomainMatrix([[QQ.convert(sp.Rational(float(x)))] for x in pi], (len(pi), 1), QQ)
    return A_q.lu_solve(B_q * pi_q).to_Matrix()


def regrouped_inertias(n: int, truth: Truth, base, plant, q_sym: sp.Matrix,
                       advance: Callable[[], None] | None = None) -> tuple[np.ndarray, ...]:
    """Spatial inertias (6 x 6 per link) with the plant's tau and the fewest ops;
    ``advance`` is called after each candidate is costed (for a progress bar)."""
    syms = [s for row in standard_symbols(n) for s in row]
    lengths = truth.exact_lengths
    params = [p for p in base.parameters if p.kind != "friction"]
    if not params:
        return plant.inertias
    # d a_d / d pi at the true lengths, exact; in SymEngine (SymPy's diff and subs of
    # every formula by every standard parameter took seconds on a 6-DOF arm)
    into, back = ToEngine(), ToSympy([])
    syms_e = [se.Symbol(s.name) for s in syms]
    L_e = {se.Symbol(k.name): into(v) for k, v in lengths.items()}
    B_exact = sp.Matrix([[back(into(p.formula).diff(s).subs(L_e)) for s in syms_e]
                         for p in params])
    B = np.array(B_exact, dtype=float)
    pi = truth.standard.ravel()
    allowed = [i for i in range(10 * n) if pi[i] != 0.0]
    # with the lengths numeric the rank can be below p (planar3: 6 of 9): r entries do
    rank = np.linalg.matrix_rank(B[:, allowed], tol=1e-9 * max(1.0, np.abs(B).max()))
    a = B @ pi
    cost_of = _InverseDynamicsCost(plant, q_sym, n, advance)
    rng = random.Random(0)
    orders = [allowed] + [rng.sample(allowed, len(allowed)) for _ in range(TRIALS - 1)]
    best_cols, best_cost = None, None
    for order in orders:
        cols = _greedy(B, order, rank)
        cost = cost_of(_inertias(_candidate(B, cols, a, 10 * n), n))
        if best_cost is None or cost < best_cost:
            best_cols, best_cost = cols, cost
    # and first-improvement swaps of one entry for another from the natural order (fixed
    # order, capped): it beat the shuffles on the PUMA when it was added (303 + 216
    # against 315 + 226 mul + add, before the factored joint transforms)
    start = _greedy(B, allowed, rank)
    ls_cols, ls_cost = _local_search(B, a, allowed, rank, start,
                                     cost_of(_inertias(_candidate(B, start, a, 10 * n), n)),
                                     cost_of, n)
    if ls_cost < best_cost:
        best_cols, best_cost = ls_cols, ls_cost
    # the chosen system solved in exact rationals (pi's doubles are exact binary
    # fractions), then rounded once: machine-independent constants; r independent rows
    # of B make it square (the others follow: a is in B's range)
    rows = _greedy(B[:, best_cols].T, list(range(len(params))), rank)
    sol = _solve_exact(B_exact[rows, best_cols], B_exact[rows, :], pi)
    regrouped = np.zeros(10 * n)
    regrouped[best_cols] = [float(x) for x in sol]
    # rounding leaves 1e-30-size residues where the float solve had exact zeros: snap
    # them, or CasADi cannot fold the terms they multiply
    regrouped[np.abs(regrouped) < 1e-12 * max(1.0, np.abs(regrouped).max())] = 0.0
    if not np.allclose(B @ regrouped, a, rtol=1e-12, atol=1e-15):
        # an arm whose numbers span many decades (1e5 kg beside 1e-9 kg) leaves the
        # regrouped solve short of 1e-12; regrouping only saves operations, so the
        # plant keeps its own inertias, whose tau is the same by construction
        return plant.inertias
    return tuple(_inertias(regrouped, n))
