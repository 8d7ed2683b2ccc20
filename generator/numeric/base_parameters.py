"""Base (minimal identifiable) parameters a_d and the regressor Y_d.

Method: numerical grouping on random samples (Gautier's approach, made exact).

1. Candidates. Y_full's column for standard parameter pi_jk is a polynomial of degree
   <= 2 in the uncertain lengths L (kinetic energy is quadratic in link-origin
   velocities, which are linear in L). Its Taylor coefficients at L = 0 split it into
   columns free of L, one per monomial mu in {1, L_a, L_a L_b}; the parameter of such a
   column is pi_jk * mu. This is how uncertain lengths leave Y_d and enter a_d
   (docs/controllers.md: a4..a9 carry lengths). Standard parameters whose true value is
   exactly zero (a COM on the link axis, a rod's axial inertia) are taken as known
   zeros and not estimated; friction adds q_dot_i and sign(q_dot_i) columns.
2. Selection. All candidate columns are sampled at random states; a column under 1e-12
   of the largest is rounding noise of an exact zero and is not kept. Walking the rest
   in a fixed preference order (fewest lengths first, then by link), a column is kept
   when it is not in the span of those already kept (relative residual > 1e-8).
3. Grouping. Each dropped column is a combination of kept ones, Y_drop = Y_keep beta;
   beta is fitted on the samples and rationalised (limit_denominator 1e12). The base
   parameter of a kept column is its own parameter plus sum beta * (dropped parameters).
4. Proof. Y_d a_d must equal Y_full pi on fresh random states, parameters and lengths,
   to 1e-9 relative, or generation stops with an internal error.

A base column that depends on q alone is gravity-type: it is divided by |g| and its
parameter multiplied by |g|, so a7 = g (m1 lc1 + (m2 + m3) l1) as in docs/controllers.md.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
import symengine as se
import sympy as sp

from ..spec import RobotSpec
from ..symbolic.dynamics import Dynamics, standard_symbols
from ..symbolic.engine import ToEngine, ToSympy
from ..symbolic.frames import exact
from ..symbolic.friction import TERMS, coulomb_shape
from ..symbolic.kinematics import Kinematics
from ..symbolic.newton_euler import PARAM_NAMES
from .casadi_bridge import to_casadi_function

KIND_ORDER = {"inertia": 0, "gravity": 1, "mixed": 2, "friction": 3}
PARAM_ORDER = {"Izz": 0, "Ixx": 1, "Iyy": 2, "Ixy": 3, "Ixz": 4, "Iyz": 5, "hx": 6, "hy": 7,
               "hz": 8, "m": 9}


@dataclass(frozen=True)
class BaseParameter:
    name: str  # a1, a2, ... (stable: same spec -> same order)
    label: str  # representative standard parameter, e.g. "l1*hx_2"
    kind: str  # inertia | gravity | mixed | friction
    formula: sp.Expr  # in standard parameters (about link origins) and lengths
    value: float  # true value


@dataclass(frozen=True)
class BaseParameterSet:
    Y_d: sp.Matrix  # n x p, no uncertain length inside
    parameters: tuple[BaseParameter, ...]

    @property
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.parameters])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)


@dataclass
class _Candidate:
    parameter: sp.Expr  # symbolic: pi_jk * mu (or a friction coefficient)
    value: float
    link: int
    pname: str
    degree: int
    column_index: int  # of Y_full (10 j + k); -1 for friction
    monomial: tuple[sp.Symbol, ...]  # mu as its factors
    factor: sp.Expr  # the Taylor factor 1/mu!
    column: sp.Matrix | None = None  # n x 1, free of uncertain lengths: kept ones only


def _length_monomials(lengths: list[sp.Symbol]) -> list[tuple[tuple[sp.Symbol, ...], sp.Expr]]:
    """Monomials of degree <= 2 with their Taylor factor 1/mu!."""
    out: list[tuple[tuple[sp.Symbol, ...], sp.Expr]] = [((), sp.Integer(1))]
    out += [((s,), sp.Integer(1)) for s in lengths]
    for a, b in itertools.combinations_with_replacement(lengths, 2):
        out.append(((a, b), sp.Rational(1, 2) if a == b else sp.Integer(1)))
    return out


ZERO_TOL = 1e-11  # relative to the largest coefficient column of the same parameter
# relative to the largest candidate column of all: below it a sampled column is zero. Far
# below any ratio of real columns' scales (lengths^2 of the arm, 1e-4 to 1e4) and far
# above double rounding of a sum that cancels exactly (1e-17 to 1e-15)
ZERO_COLUMN = 1e-12


def _uncertain_lengths(dyn: Dynamics, Y_full: se.DenseMatrix):
    """The uncertain lengths (true values), and those Y_full depends on (sorted): SymPy's
    free-symbol scan of Y_full cost seconds on a 6-DOF arm, SymEngine's does not."""
    L_true = dyn.truth.lengths
    names = {s.name for s in Y_full.free_symbols}
    return L_true, sorted((s for s in L_true if s.name in names), key=lambda s: s.name)


def _coefficient_samples(kin: Kinematics, dyn: Dynamics, L_dyn: list[sp.Symbol],
                         states: np.ndarray, advance: Callable[[], None] = lambda: None
                         ) -> tuple[dict[tuple, np.ndarray], ca.Function]:
    """Every Taylor coefficient of Y_full in the lengths, sampled, without symbolic
    differentiation: Y_full is a polynomial of degree <= 2 in them, so its values at
    L = 0, +-e_a and e_a + e_b give each coefficient exactly (to rounding). Returns
    {monomial: (count * n, 10 n)} for the monomials of ``_length_monomials``."""
    n = kin.q.shape[0]
    Lsym = sp.Matrix(L_dyn) if L_dyn else sp.zeros(0, 1)
    fn = to_casadi_function("y_full", [("q", kin.q), ("q_dot", kin.q_dot),
                                       ("v", dyn.q_dot_r), ("w", dyn.q_ddot_r), ("L", Lsym)],
                            [("Y", dyn.Y_full)])
    count, k = states.shape[2], len(L_dyn)
    # one mapped call per L, through CasADi's buffer interface: numpy memory in and out
    # (a DM result's conversion to numpy cost more than the evaluation itself)
    buffer, evaluate = fn.map(count).buffer()
    inputs = [np.asfortranarray(a, dtype=float).ravel(order="F") for a in states]
    L_in = np.zeros(max(k, 1) * count)
    result = np.zeros(n * 10 * n * count)
    for i, a in enumerate(inputs):
        buffer.set_arg(i, memoryview(a))
    buffer.set_arg(len(inputs), memoryview(L_in))
    buffer.set_res(0, memoryview(result))

    def at(L: np.ndarray) -> np.ndarray:
        L_in[:k * count] = np.repeat(L[:, None], count, axis=1).ravel(order="F")
        evaluate()
        advance()
        out = result.reshape(n, -1, count, order="F")
        return out.transpose(2, 0, 1).reshape(count * n, -1).copy()

    eye = np.eye(k)
    f0 = at(np.zeros(k))
    coef: dict[tuple, np.ndarray] = {(): f0}
    plus = [at(eye[a]) for a in range(k)]
    minus = [at(-eye[a]) for a in range(k)]
    for a, s in enumerate(L_dyn):
        coef[(s,)] = (plus[a] - minus[a]) / 2
        coef[(s, s)] = (plus[a] + minus[a]) / 2 - f0
    for a, b in itertools.combinations(range(k), 2):
        both = at(eye[a] + eye[b])
        coef[(L_dyn[a], L_dyn[b])] = (both - f0 - coef[(L_dyn[a],)] - coef[(L_dyn[b],)]
                                      - coef[(L_dyn[a], L_dyn[a])] - coef[(L_dyn[b], L_dyn[b])])
    return coef, fn


def _candidates(spec: RobotSpec, kin: Kinematics, dyn: Dynamics, states: np.ndarray,
                lengths: tuple, advance: Callable[[], None] = lambda: None
                ) -> tuple[list[_Candidate], np.ndarray, ca.Function]:
    """Every candidate column with its samples (count * n values each), and Y_full as a
    CasADi function of the state and the lengths."""
    n = spec.n
    pi_true = dyn.truth.standard
    pi_sym = standard_symbols(n)
    L_true, L_dyn = lengths
    coef, yfull = _coefficient_samples(kin, dyn, L_dyn, states, advance)
    monos = _length_monomials(L_dyn)
    cands, samples = [], []
    for j in range(n):
        for k, pname in enumerate(PARAM_NAMES):
            if pi_true[j, k] == 0.0:
                continue  # a known zero of the spec, not estimated
            col = 10 * j + k
            scale = max(float(np.max(np.abs(coef[m][:, col]))) for m, _ in monos)
            for mono, factor in monos:
                w = coef[mono][:, col]
                if scale == 0 or float(np.max(np.abs(w))) <= ZERO_TOL * scale:
                    continue
                value = float(pi_true[j, k]) * float(np.prod([L_true[s] for s in mono]))
                cands.append(_Candidate(pi_sym[j][k] * sp.Mul(*mono), value, j, pname,
                                        len(mono), col, mono, factor))
                samples.append(w)
    # friction.py's terms at the reference velocity v (q_dot_r in the controllers): F(v),
    # so Y_d(q, q_dot, q_dot, q_ddot) a_d is still the arm's torque, and in the control
    # laws the friction is fed forward from the smooth q_dot_r, not fed back through the
    # measured q_dot (a Coulomb sign(q_dot) fed back relays: a light wrist with 1 N m of
    # it chattered between its +-30 N m limits every period)
    v = states[2]  # (n, count)
    for i, link in enumerate(spec.links):
        width = link.coulomb_width
        # viscous and Coulomb where > 0, the offset where given
        for pname, coeff, sym, num in (
                ("fv", link.viscous, dyn.q_dot_r[i], v[i]),
                ("fc", link.coulomb, coulomb_shape(dyn.q_dot_r[i], width),
                 coulomb_shape(v[i], width, np)),
                ("fo", link.torque_offset, sp.Integer(1), np.ones_like(v[i]))):
            if (coeff or 0) > 0 or (pname == "fo" and coeff is not None):
                col = sp.zeros(n, 1)
                col[i] = sym
                w = np.zeros((v.shape[1], n))
                w[:, i] = num
                cands.append(_Candidate(sp.Symbol(f"{pname}_{i + 1}", real=True), coeff, i,
                                        pname, 0, -1, (), sp.Integer(1), col))
                samples.append(w.reshape(-1))
    return cands, (np.column_stack(samples) if samples else np.zeros((0, 0))), yfull


def _symbolic_columns(kin: Kinematics, dyn: Dynamics, Y_full: se.DenseMatrix,
                      cands: list[_Candidate], L_dyn: list[sp.Symbol]) -> None:
    """The length-free symbolic column of each candidate that needs one (the kept):
    its Taylor coefficient by entry-wise diff, then lengths -> 0, in SymEngine (SymPy's
    took seconds per 6-DOF arm; SymPy's canonical form of the result is the same).
    Derivatives are shared by monomial prefix: d/dl1 serves l1 and l1*l2 alike."""
    back = ToSympy([*kin.q, *kin.q_dot, *dyn.q_dot_r, *dyn.q_ddot_r, *L_dyn])
    L_e = {s: se.Symbol(s.name) for s in L_dyn}
    zero_L = {e: 0 for e in L_e.values()}
    derivs: dict[tuple, list] = {}
    for c in cands:
        if c.column is not None:
            continue
        base = (c.column_index,)
        if base not in derivs:
            derivs[base] = [Y_full[i, c.column_index] for i in range(Y_full.rows)]
        for cut in range(1, len(c.monomial) + 1):
            key = base + c.monomial[:cut]
            if key not in derivs:
                x = L_e[c.monomial[cut - 1]]
                derivs[key] = [e.diff(x) for e in derivs[key[:-1]]]
        part = derivs[base + c.monomial]
        c.column = sp.Matrix([back(e.subs(zero_L) if zero_L else e) * c.factor for e in part])


RATIONAL_TOL = 1e-13  # relative: the fit's own rounding, far below any real rounding
RATIONAL_PLACES = 12


def _rationalise(beta: float) -> sp.Rational:
    """A fitted coefficient as an exact number: the shortest decimal within the fit's
    rounding (RATIONAL_TOL) when one of at most RATIONAL_PLACES places exists, else the
    double itself at full precision.

    Coefficients are polynomials of degree <= 2 in the spec's decimal lengths (a2**2 =
    0.18645124), so a short decimal is the exact value. A geometry with constant
    irrational trigonometry (a tilted joint: sin(0.2)**2) has none: such a coefficient
    used to be rounded to the shortest decimal within 1e-10 (82182717/2000000000), which
    left Y_d a_d 1e-10 away from the plant's torques; now it keeps every digit of the
    fit. A fit that is not exact is caught by ``_prove``.
    """
    beta = float(beta)
    for places in range(RATIONAL_PLACES + 1):
        rounded = round(beta, places)
        if abs(rounded - beta) <= RATIONAL_TOL * max(1.0, abs(beta)):
            if rounded == int(rounded):
                return sp.Integer(int(rounded))
            return sp.Rational(repr(rounded))
    return sp.Rational(repr(beta))


def _evaluate(fn: ca.Function, args: list[np.ndarray], n: int) -> np.ndarray:
    """Candidate columns at a batch of states: args are (n, count); result (n, ncols, count).

    ``map()`` concatenates the per-sample n x ncols blocks horizontally.
    """
    count = args[0].shape[1]
    out = np.array(fn.map(count)(*[ca.DM(a) for a in args]))
    return out.reshape(n, -1, count, order="F")


def _kinds(fn: ca.Function, keep: list[int], n: int, rng: np.random.Generator) -> list[str]:
    """gravity: the column depends on q alone; inertia: it vanishes at v = w = 0.

    Decided numerically on the candidate function: a symbolic substitution over the
    regressor's trees costs seconds per column on a 6-DOF arm.
    """
    count = 6
    q = rng.uniform(-np.pi, np.pi, (n, count))
    rand = [rng.uniform(-np.pi, np.pi, (n, count)) for _ in range(3)]
    zero = np.zeros((n, count))
    full = _evaluate(fn, [q, *rand], n)[:, keep, :]
    only_q = _evaluate(fn, [q, zero, zero, zero], n)[:, keep, :]
    no_ref = _evaluate(fn, [q, rand[0], zero, zero], n)[:, keep, :]
    kinds = []
    for c in range(len(keep)):
        scale = max(1e-300, float(np.max(np.abs(full[:, c, :]))))
        if np.max(np.abs(full[:, c, :] - only_q[:, c, :])) <= 1e-12 * scale:
            kinds.append("gravity")
        elif np.max(np.abs(no_ref[:, c, :])) <= 1e-12 * scale:
            kinds.append("inertia")
        else:
            kinds.append("mixed")
    return kinds


def work_units(spec: RobotSpec) -> int:
    """About how many times find_base_parameters calls ``advance`` (at most this): one
    per sampling of Y_full, one per candidate column it selects from."""
    k = len(spec.uncertain)
    samplings = 1 + 2 * k + k * (k - 1) // 2
    monomials = 1 + k + k * (k + 1) // 2
    return samplings + 10 * spec.n * monomials + 2 * spec.n


def find_base_parameters(spec: RobotSpec, kin: Kinematics, dyn: Dynamics,
                         seed: int = 20261213,
                         advance: Callable[[], None] = lambda: None) -> BaseParameterSet:
    """Base parameter set, Y_d and the map from standard parameters to a_d; ``advance``
    is called as the work goes (``work_units``: how often), for a progress bar."""
    rng = np.random.default_rng(seed)
    # the selection wants about three rows per candidate; there are at most 10 per link
    # and monomial, plus two friction columns per link (three with an offset), and each
    # state gives n rows
    Y_full = ToEngine().matrix(dyn.Y_full)
    lengths = _uncertain_lengths(dyn, Y_full)
    friction = 3 if any(lk.torque_offset is not None for lk in spec.links) else 2
    count = 3 * (10 * len(_length_monomials([None] * len(lengths[1]))) + friction) + 8
    states = rng.uniform(-np.pi, np.pi, size=(4, spec.n, count))
    cands, W, yfull = _candidates(spec, kin, dyn, states, lengths, advance)
    order = sorted(range(len(cands)), key=lambda i: (
        cands[i].pname in TERMS, cands[i].degree, cands[i].link,
        PARAM_ORDER.get(cands[i].pname, 10), str(cands[i].parameter)))
    cands = [cands[i] for i in order]
    W = W[:, order] if len(order) else W
    norms = np.linalg.norm(W, axis=0)
    # a column this far below the largest is rounding noise of an exact zero (the
    # Baxter's hz_2: 2.5e-15 against 169, 1.5e-17 relative); normalised, noise would
    # pass the span test below as a new direction
    zero = ZERO_COLUMN * (float(norms.max()) if len(norms) else 0.0)
    keep: list[int] = []
    basis = np.zeros((W.shape[0], 0))
    for idx in range(len(cands)):
        advance()
        if norms[idx] <= zero:
            continue
        col = W[:, idx] / norms[idx]
        resid = col - basis @ (basis.T @ col)
        resid = resid - basis @ (basis.T @ resid)  # re-orthogonalise (Gram-Schmidt twice)
        if np.linalg.norm(resid) > 1e-8:
            keep.append(idx)
            basis = np.column_stack([basis, resid / np.linalg.norm(resid)])
    drop = [i for i in range(len(cands)) if i not in keep]
    beta = (np.linalg.lstsq(W[:, keep], W[:, drop], rcond=None)[0] if drop
            else np.zeros((len(keep), 0)))

    _symbolic_columns(kin, dyn, Y_full, [cands[i] for i in keep], lengths[1])
    fn = to_casadi_function("kept", [("q", kin.q), ("q_dot", kin.q_dot),
                                     ("v", dyn.q_dot_r), ("w", dyn.q_ddot_r)],
                            [("Y", sp.Matrix.hstack(*[cands[i].column for i in keep])
                              if keep else sp.zeros(spec.n, 0))])
    kinds = _kinds(fn, list(range(len(keep))), spec.n, rng)
    g_norm = sp.sqrt(sum(exact(x) ** 2 for x in spec.gravity))
    params = []
    for r, idx in enumerate(keep):
        c = cands[idx]
        formula = c.parameter
        value = c.value
        for d_pos, d_idx in enumerate(drop):
            b = beta[r, d_pos]
            if abs(b) < 1e-12:
                continue
            coef = _rationalise(b)
            formula += coef * cands[d_idx].parameter
            value += float(coef) * cands[d_idx].value
        column = c.column
        kind = "friction" if c.pname in TERMS else kinds[r]
        if kind == "gravity" and g_norm != 0:
            column = column / g_norm
            formula = g_norm * formula
            value = value * float(g_norm)
        params.append((kind, c, column, formula, value))

    params.sort(key=lambda t: (KIND_ORDER[t[0]], t[1].degree, PARAM_ORDER.get(t[1].pname, 10),
                               t[1].link, str(t[1].parameter)))
    Y_d = sp.Matrix.hstack(*[t[2] for t in params]) if params else sp.zeros(spec.n, 0)
    # p1..pN: distinct from every length name (a DH table's a3, an MDH's a4)
    base = tuple(BaseParameter(name=f"p{i + 1}", label=str(t[1].parameter), kind=t[0],
                               formula=t[3], value=t[4])
                 for i, t in enumerate(params))
    result = BaseParameterSet(Y_d=Y_d, parameters=base)
    _prove(spec, kin, dyn, result, cands, rng, lengths[1], yfull)
    return result


def _prove(spec: RobotSpec, kin: Kinematics, dyn: Dynamics, base: BaseParameterSet,
           cands: list[_Candidate], rng: np.random.Generator, L_dyn: list[sp.Symbol],
           yfull: ca.Function) -> None:
    """Y_d a_d(pi, L) == Y_full(L) pi + F(v), at random pi and L, numerically: the grouped
    regressor (its own CasADi function) against the standard one (``yfull``), so the
    check multiplies numbers, not the large symbolic matrices."""
    pi_true = dyn.truth.standard
    pi_sym = standard_symbols(spec.n)
    values = {s: float(rng.uniform(0.5, 2.0)) for s in L_dyn}
    pi_vec = []
    for j in range(spec.n):
        for k in range(10):
            s = pi_sym[j][k]
            values[s] = 0.0 if pi_true[j, k] == 0.0 else float(rng.uniform(0.5, 2.0))
            pi_vec.append(values[s])
    for c in cands:
        for s in c.parameter.free_symbols:
            values.setdefault(s, float(rng.uniform(0.5, 2.0)))
    a_d = np.array([float(p.formula.xreplace({k: sp.Float(v) for k, v in values.items()}))
                    for p in base.parameters])
    ins = [("q", kin.q), ("q_dot", kin.q_dot), ("v", dyn.q_dot_r), ("w", dyn.q_ddot_r)]
    yd = to_casadi_function("prove", ins, [("Y", base.Y_d)]) if len(a_d) else None
    L = np.array([values[s] for s in L_dyn])
    for _ in range(5):
        args = [rng.uniform(-np.pi, np.pi, spec.n) for _ in range(4)]
        left = np.array(yd(*args)).reshape(spec.n, -1) @ a_d if yd is not None \
            else np.zeros(spec.n)
        right = np.array(yfull(*args, L)).reshape(spec.n, -1) @ np.array(pi_vec)
        for c in cands:  # friction: v_i, s(v_i) or 1 times its coefficient (F(v))
            if c.pname in TERMS:
                qd = args[2][c.link]
                shape = {"fv": qd, "fo": 1.0, "fc": float(coulomb_shape(
                    qd, spec.links[c.link].coulomb_width, np))}[c.pname]
                right[c.link] += values[c.parameter] * shape
        scale = max(1.0, float(np.max(np.abs(right))))
        if np.max(np.abs(left - right)) > 1e-9 * scale:
            raise AssertionError("base parameter grouping does not reproduce the regressor; "
                                 "this is a generator bug, please report it with the spec")
