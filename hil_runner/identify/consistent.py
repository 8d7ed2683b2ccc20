"""Physically consistent WLS: the base parameters a_d = A pi of standard link parameters
pi that a rigid body can have, each link's 4 x 4 pseudo-inertia positive semidefinite
(P. M. Wensing, S. Kim, J.-J. E. Slotine, "Linear matrix inequalities for physically
consistent inertial parameter identification", IEEE RA-L 3(1), 2018), friction >= 0,
solved as a semidefinite program with cvxpy and Clarabel (SCS if Clarabel is missing).

pi per link j, about its frame's origin: m, h = m c (hx, hy, hz) and the inertia
I (Ixx, Ixy, Ixz, Iyy, Iyz, Izz); its pseudo-inertia is
    J = [[tr(I)/2 1 - I, h], [h^T, m]],
and J >= 0 holds exactly when some mass density has these moments (which implies the
triangle inequalities of I's principal moments). A comes from the manifest's formulas
of a_d in the standard parameters, with the uncertain lengths at their spec values.
"""

from __future__ import annotations

import functools

import numpy as np

from ..package import Package, RunnerError

NAMES = ("m", "hx", "hy", "hz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
FRICTION = ("fv", "fc", "fo")  # viscous, Coulomb, constant offset: the spec's friction terms


def standard_map(pkg: Package) -> tuple[np.ndarray, list[str]]:
    """A (p x (10 n + friction)) with a_d = A pi, and pi's names (m_1, ..., fv_1, ...)."""
    A, names = _standard_map(pkg.n, tuple((e["name"], e["formula"])
                                          for e in pkg.manifest["a_d"]),
                             tuple((e["name"], e["value"]) for e in pkg.manifest["a_k"]))
    return A.copy(), list(names)


@functools.lru_cache(maxsize=8)
def _standard_map(n: int, formulas: tuple[tuple[str, str], ...],
                  a_k: tuple[tuple[str, float], ...]) -> tuple[np.ndarray, tuple[str, ...]]:
    """standard_map of the manifest's formulas, once per arm: SymPy takes 0.4 s for a
    PUMA's, which every PC-WLS fit (a Monte Carlo's hundred) would pay again."""
    import sympy as sp

    names = [f"{k}_{j + 1}" for j in range(n) for k in NAMES]
    names += [f"{f}_{j + 1}" for f in FRICTION for j in range(n)]
    syms = {nm: sp.Symbol(nm, real=True) for nm in names}
    lengths = {name: sp.Float(value) for name, value in a_k}
    A = np.zeros((len(formulas), len(names)))
    for r, (name, formula) in enumerate(formulas):
        local = {**{k: sp.Symbol(k, real=True) for k in lengths}, **syms}
        expr = sp.expand(sp.sympify(formula, locals=local).subs(
            {sp.Symbol(k, real=True): v for k, v in lengths.items()}))
        for c, nm in enumerate(names):
            A[r, c] = float(expr.coeff(syms[nm]))
        rest = sp.expand(expr - sum(sp.Float(A[r, c]) * syms[nm]
                                    for c, nm in enumerate(names)))
        if rest.free_symbols or abs(float(rest)) > 1e-12 * max(1.0, np.abs(A[r]).max()):
            raise RunnerError(f"{name} = {formula} is not linear in the standard "
                              "parameters: regenerate the package")
    used = np.abs(A).max(axis=0) > 0
    # the friction columns no formula uses (a joint without friction) stay out
    keep = [c for c, nm in enumerate(names) if used[c] or not nm.startswith(FRICTION)]
    return A[:, keep], tuple(names[c] for c in keep)


def pseudo_rows(p) -> list[list]:
    """The rows of J = [[tr(I)/2 1 - I, h], [h^T, m]] of one link's 10 standard
    parameters (m, hx, hy, hz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz): numbers, or the solver's
    expressions (one layout for the constraint and for numpy's check of it)."""
    m, hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = p
    half = 0.5 * (ixx + iyy + izz)
    return [[half - ixx, -ixy, -ixz, hx], [-ixy, half - iyy, -iyz, hy],
            [-ixz, -iyz, half - izz, hz], [hx, hy, hz, m]]


def pseudo_inertia(p: np.ndarray) -> np.ndarray:
    """J of one link's 10 standard parameters (numpy)."""
    return np.array(pseudo_rows(p), dtype=float)


def solve(pkg: Package, Hw: np.ndarray, tw: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                  list[str]]:
    """(a_d, pi, pi's names) minimising |Hw a_d - tw|^2 over physically consistent pi."""
    try:
        import cvxpy as cp
    except ImportError:
        raise RunnerError("--method pc-wls solves a semidefinite program with cvxpy: pip "
                          "install cvxpy clarabel (or manipgen[identify])") from None
    A, names = standard_map(pkg)
    n = pkg.n
    spec = pkg.manifest.get("standard") or {}
    prior = np.array([float(spec.get(nm, 0.0)) for nm in names])
    # a known zero of the spec (a centre of mass on an axis by symmetry) is no base
    # parameter's: no formula has it, and the data cannot move it; left free, the
    # solver put 1.8e-4 kg m there, and a spec written from it had 56 base parameters
    # where the identified package had 53
    unseen = np.abs(A).max(axis=0) == 0
    pinned = [i for i, nm in enumerate(names) if spec and unseen[i] and nm in spec
              and prior[i] == 0.0]
    # scaled so that the solver sees numbers near 1 (its tolerances are absolute): pi =
    # D y with D each standard parameter's size as the data sees it (1 / its column's
    # norm in Hw A, scaled by the torques'), each link's pseudo-inertia divided by its
    # largest D; unscaled, a PUMA's wrist (inertias 1e-4 of the shoulder's) came out
    # 13-70 times its Cramér-Rao bound and biased by 11 standard deviations
    G = Hw @ A
    cols = np.linalg.norm(G, axis=0)
    t_scale = max(float(np.linalg.norm(tw)), 1e-300)
    big = max(float(cols.max()), 1e-300)
    D = t_scale / np.where(cols > 1e-12 * big, cols, big)  # unseen: the best-seen one's
    y = cp.Variable(len(names))
    resid = (G * D / t_scale) @ y - tw / t_scale
    idx = {nm: i for i, nm in enumerate(names)}
    link_scale = [max(D[idx[f"{k}_{j + 1}"]] for k in NAMES) for j in range(n)]

    def consistent(x) -> list:
        """Each link's pseudo-inertia >= 0, friction >= 0, of the expression x (pi)."""
        cons = []
        for j in range(n):
            J = cp.bmat(pseudo_rows([x[idx[f"{k}_{j + 1}"]] / link_scale[j]
                                     for k in NAMES]))
            cons.append(0.5 * (J + J.T) >> 0)
        # friction takes energy out; a constant offset (fo) may have either sign
        return cons + [x[i] >= 0 for nm, i in idx.items() if nm.startswith(("fv", "fc"))] \
            + [x[i] == 0 for i in pinned]

    _solved(cp.Problem(cp.Minimize(cp.sum_squares(resid)), consistent(cp.multiply(D, y))),
            y)
    first = D * np.asarray(y.value, dtype=float)
    first[pinned] = 0.0
    # where the base parameters leave pi free (a planar link's Ixx; a mass seen only
    # through m c) the solver stops anywhere (4.9 kg for planar3's 0.15 kg link1): move
    # it, within A's null space (a_d = A pi exactly unchanged), to the consistent set
    # nearest the spec's own values (the package's manifest "standard"; the smallest
    # set for a package without it: its masses came out 0.003-0.67 kg against the
    # arm's 0.67-1.19)
    _, sv, vt = np.linalg.svd(A)
    rank = int(np.sum(sv > 1e-10 * sv[0])) if sv.size else 0
    null = vt[rank:].T
    value = first
    if null.shape[1]:
        # in units of first's largest value (the smallest set in pi's own norm, as the
        # solver sees numbers near 1)
        size = max(float(np.abs(first).max()), 1e-300)
        z = cp.Variable(null.shape[1])
        moved = first + size * (null @ z)
        try:
            _solved(cp.Problem(cp.Minimize(cp.sum_squares((moved - prior) / size)),
                               consistent(moved)), z)
            smallest = first + size * (null @ np.asarray(z.value, dtype=float))
            # a refinement only: kept where numpy, not the solver, finds it a rigid body
            smallest[pinned] = 0.0  # the solver's 1e-12 where the constraint holds it
            if _rigid(smallest, n):
                value = smallest
        except RunnerError:
            pass
    return A @ value, value, names


def _rigid(pi: np.ndarray, n: int, tol: float = 1e-9) -> bool:
    """Every link's pseudo-inertia positive semidefinite (to tol of its size)."""
    for j in range(n):
        J = pseudo_inertia(pi[10 * j:10 * j + 10])
        if np.linalg.eigvalsh(J).min() < -tol * max(1.0, float(np.abs(J).max())):
            return False
    return True


def _solved(problem, var) -> None:
    """Solve with Clarabel (SCS if it fails or is missing); RunnerError if neither does."""
    import cvxpy as cp

    for solver in ("CLARABEL", "SCS"):
        if solver in cp.installed_solvers():
            try:
                problem.solve(solver=solver)
            except cp.error.SolverError:
                continue
            if problem.status in ("optimal", "optimal_inaccurate") and var.value is not None:
                return
    raise RunnerError(f"the semidefinite program did not solve ({problem.status})")
