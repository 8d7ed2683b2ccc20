"""Excitation design (``hil-run excite``): a joint-space finite Fourier series (Swevers et
al. 1997; scenario/fourier.py) whose stacked inverse-dynamics regressor is as well
conditioned as the arm's limits allow.

The design variables are each joint's centre and the amplitudes of K harmonics of a
fundamental period T. Over samples of one period, H = Y_d(q_d, q_dot_d, q_dot_d,
q_ddot_d) is stacked and its columns scaled by the spec's nominal values (so that the
criterion speaks of relative precision, whatever each parameter's unit):

- ``cond``: log cond(H_s), Swevers' criterion;
- ``logdet``: -log det(H_s^T H_s / N), D-optimality.

Each is minimised by SLSQP (SciPy) within the spec's limits on the samples: q inside
the position limits less a margin, |q_dot| and |tau| = |H a_d| below a fraction of the
velocity and torque limits, and J(q_d) no worse conditioned than KAPPA times the base
scenario's worst pose along its own path (the task-space controllers divide by J).
The result is checked on a fine grid afterwards and, where a sample between the design
points crossed a limit, moved back towards the (small, feasible) first guess until none
does. A joint without a velocity limit in the spec moves at most DEFAULT_SPEED.

What the controllers make of it: they track x_d = fk(q_d); an arm with as many joints
as task coordinates moves along q_d, a redundant one along the minimum-norm motion of
the task. ``assess`` therefore rates a trajectory on the motion that tracks its x_d
exactly (tuning.nominal's), for the base circle and the design alike.

The written scenario keeps the base's gains, adaptation included, or on request holds
the dynamic estimates (Gamma_d = 0), a fixed controller while identification's data is
logged: adapting over a long, wide motion can ruin a light link's loop (the PUMA 560's
wrist under puma560-circle's Gamma_d reached 31 rad/s in SIL on its excitation, under 0.3
rad/s with Gamma_d = 0), where an arm whose feedback is weak against its gravity
(planar3's paper gains) needs the adaptation to track at all. The closed-loop check
therefore holds the tracked run to each joint's velocity limit, not only to staying
bounded.

This module designs the motion; excite_scenario.py writes the scenario file and
excite_check.py runs the closed-loop check.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from contract.manifest import DEFAULT_SPEED

from ..bind import Kernels
from ..package import Package, RunnerError
from ..scenario import Circle, Fourier, Scenario
from ..scenario.tuning import tracking_motion
from .choices import CRITERIA

POSITION_MARGIN = 0.05  # of each joint's range, kept clear at both ends
# the shares of the velocity and torque limits the motion may take by default: the
# rest is the controller's, to track from estimates that are off (docs/identify.md,
# "Choices, measured")
VELOCITY_SHARE = 0.5
TORQUE_SHARE = 0.5
KAPPA = 3.0  # cond(J) along the design at most this times the base path's worst
SAMPLES_PER_HARMONIC = 16  # design points per period per harmonic
FINE = 2000  # points per period of the final check
TRIES, SHRINK = 6, 0.7  # closed-loop checks, and the amplitude factor between them
SLACK = 1e-3  # of a limit: an iterate this close counts (the fine check then shrinks it)
SMOOTH = 0.05  # the design's Coulomb sign: tanh(q_dot / (SMOOTH x the speed limit))


@dataclass
class Assessment:
    """How well a motion determines a_d: over samples at the scenario's period."""

    condition: float  # cond of the column-scaled H
    bound: np.ndarray  # per parameter: sqrt((H^T H)^-1)_jj / |a_j| for unit torque noise
    samples: int

    @property
    def worst(self) -> float:
        return float(np.max(self.bound))


@dataclass
class Design:
    trajectory: Fourier
    criterion: str
    iterations: int
    status: str
    designed: Assessment  # on q_d itself
    realised: Assessment  # on the motion that tracks x_d = fk(q_d) exactly
    base: Assessment  # the base scenario's circle, on its own tracking motion
    shrunk: float  # how far the optimum was pulled back to keep within limits (1: not)
    times: np.ndarray  # one period at the scenario's ts
    tau: np.ndarray  # the torque q_d takes (inverse dynamics), at ``times``
    start: float = math.nan  # the criterion at the first guess
    binding: list[str] | None = None  # the constraints that held the optimum back


def _scale(pkg: Package) -> np.ndarray:
    """Each parameter's size: |nominal|, floored at 1e-3 of the largest (a zero base
    parameter still has a precision to speak of)."""
    a = pkg.a_d_values
    return np.maximum(np.abs(a), 1e-3 * max(float(np.max(np.abs(a), initial=0.0)), 1e-12))


def assess(kernels: Kernels, pkg: Package, q, q_dot, q_ddot) -> Assessment:
    """cond and per-parameter bounds of the motion (q, q_dot, q_ddot): (N, n) each."""
    H = kernels["regressor_id"](q, q_dot, q_ddot).reshape(-1, len(pkg.a_d_names))
    _, sv, vt = np.linalg.svd(H * _scale(pkg), full_matrices=False)
    rank = int(np.sum(sv > 1e-10 * sv[0])) if sv[0] > 0 else 0
    cond = float(sv[0] / sv[-1]) if rank == len(sv) else math.inf
    # a parameter the motion determines has no share in H's null space; its bound is
    # the pseudo-inverse's (the bound of that one parameter, the others free)
    V, s = vt[:rank].T, sv[:rank]
    null = np.linalg.norm(vt[rank:], axis=0) if rank < len(sv) else np.zeros(len(sv))
    bound = np.sqrt(np.sum((V / s) ** 2, axis=1))
    bound = np.where(null > 1e-6, math.inf, bound)
    return Assessment(cond, bound, len(q))


def speed_limits(pkg: Package) -> np.ndarray:
    """Each joint's velocity limit; DEFAULT_SPEED where the spec gives none: without one
    the optimum races through the range (and past singular poses between the design
    points)."""
    return np.array([j.get("velocity_limit") or DEFAULT_SPEED[j["type"]]
                     for j in pkg.manifest["joints"]], float)


class _Problem:
    """The design's variables z = [c, S.ravel(), C.ravel()], its criterion and its
    constraints (each >= 0), on ``times``; one regressor evaluation per z."""

    def __init__(self, pkg: Package, kernels: Kernels, base: Scenario, harmonics: int,
                 period: float, criterion: str, kappa_max: float,
                 shares: tuple[float, float] = (VELOCITY_SHARE, TORQUE_SHARE)):
        self.pkg, self.k, self.n, self.K = pkg, kernels, pkg.n, harmonics
        self.shares = shares
        self.period, self.criterion, self.kappa_max = period, criterion, kappa_max
        self.times = np.linspace(0.0, period, SAMPLES_PER_HARMONIC * harmonics,
                                 endpoint=False)
        self.scale = _scale(pkg)
        self.a_d, self.a_k = pkg.a_d_values, pkg.a_k_values
        joints = pkg.manifest["joints"]
        self.pos = [(i, j["position_limits"]) for i, j in enumerate(joints)
                    if j.get("position_limits")]
        self.vel = speed_limits(pkg)
        tau_max = next(iter(base.configs.values())).tau_max
        self.tau = np.where(np.asarray(tau_max, float) < 1e29, tau_max, math.inf)
        self.axes = base.trajectory.axes
        # the Coulomb columns (fc_j alone), designed on a smooth sign: sign(q_dot) at
        # the motion's rest start gave SLSQP gradients of 8e3 against 1.7 elsewhere,
        # and it stopped after 2 iterations ("Inequality constraints incompatible")
        self.coulomb = [(c, int(e["formula"][3:]) - 1) for c, e in enumerate(pkg.manifest["a_d"])
                        if e["kind"] == "friction" and e["formula"].startswith("fc_")
                        and e["formula"][3:].isdigit()]
        self.width = SMOOTH * self.vel
        self._z: np.ndarray | None = None
        self._eval: tuple | None = None
        self.labels: list[str] = []  # one per constraint block: what it limits

    def trajectory(self, z: np.ndarray) -> Fourier:
        n, K = self.n, self.K
        return Fourier(period=self.period, center=z[:n].copy(),
                       sine=z[n:n + n * K].reshape(n, K).copy(),
                       cosine=z[n + n * K:].reshape(n, K).copy(),
                       plant=self.pkg.plant, m=self.pkg.m, axes=self.axes)

    def _evaluate(self, z: np.ndarray) -> tuple:
        if self._z is not None and np.array_equal(z, self._z):
            return self._eval
        q, qd, qdd = self.trajectory(z).joints(self.times)
        H = self.k["regressor_id"](q, qd, qdd)  # (N, n, p)
        for c, j in self.coulomb:
            H[:, j, c] = np.tanh(qd[:, j] / self.width[j])
        tau = H @ self.a_d
        Hs = H.reshape(-1, H.shape[-1]) * self.scale
        sv = np.linalg.svd(Hs, compute_uv=False)
        if self.criterion == "cond":
            f = math.log(sv[0] / sv[-1]) if sv[-1] > 0 else 1e3
        else:
            f = -float(np.sum(np.log(np.maximum(sv, 1e-300) ** 2 / len(self.times))))
        kappa = _kappa(self.k, q, self.a_k)
        # one constraint per sample (smooth in z, which SLSQP's linearisation needs),
        # each relative to its limit
        g, labels = [], []
        names = self.pkg.joint_names
        for i, (lo, hi) in self.pos:
            pad = POSITION_MARGIN * (hi - lo)
            g += [((hi - pad) - q[:, i]) / (hi - lo), (q[:, i] - (lo + pad)) / (hi - lo)]
            labels += [f"{names[i]}'s upper position limit (less {100 * POSITION_MARGIN:g} "
                       "%)", f"{names[i]}'s lower position limit"]
        for lim, v, what in ((self.shares[0] * self.vel, qd, "velocity"),
                             (self.shares[1] * self.tau, tau, "torque")):
            for i in np.flatnonzero(np.isfinite(lim)):
                g.append(1.0 - (v[:, i] / lim[i]) ** 2)
                labels.append(f"{names[i]}'s {what} at --share of its limit "
                              f"({lim[i]:.3g})")
        g.append(math.log(self.kappa_max) - np.log(kappa))
        labels.append(f"cond(J) at most {KAPPA:g}x the base path's worst")
        self.labels = labels
        g = np.concatenate(g)
        self._z, self._eval = z.copy(), (f, g)
        return self._eval

    def at_rest(self, z: np.ndarray) -> np.ndarray:
        """q_dot_d(0) and q_ddot_d(0), zero for a start (and so, periodic, an end) at
        rest: sum_k k S_jk = 0 and sum_k k^2 C_jk = 0, linear in z."""
        n, K = self.n, self.K
        k = np.arange(1, K + 1)
        S, C = z[n:n + n * K].reshape(n, K), z[n + n * K:].reshape(n, K)
        return np.concatenate([S @ k, C @ k ** 2])

    def rest_projected(self, z: np.ndarray) -> np.ndarray:
        """z with its first harmonics set so that ``at_rest`` is zero to the last bit
        (SLSQP meets equalities to its tolerance only)."""
        n, K = self.n, self.K
        if K == 1:
            return z
        k = np.arange(2, K + 1)
        S = z[n:n + n * K].reshape(n, K).copy()
        C = z[n + n * K:].reshape(n, K).copy()
        S[:, 0], C[:, 0] = -S[:, 1:] @ k, -C[:, 1:] @ k ** 2
        return np.concatenate([z[:n], S.ravel(), C.ravel()])

    def objective(self, z: np.ndarray) -> float:
        return self._evaluate(z)[0]

    def binding(self, z: np.ndarray, tol: float = 1e-3) -> list[str]:
        """The constraints that hold the design back at z: each block (a joint's limit,
        the conditioning bound) whose tightest sample is within tol of it."""
        g = self.constraints(z)
        N = len(self.times)
        return [label for b, label in enumerate(self.labels)
                if float(np.min(g[b * N:(b + 1) * N])) <= tol]

    def constraints(self, z: np.ndarray) -> np.ndarray:
        return self._evaluate(z)[1]


def _start(problem: _Problem, base: Scenario, seed: int) -> np.ndarray:
    """A feasible first guess: centred on the base scenario's start pose, harmonics of
    random phase with amplitudes falling as 1/k, halved until every constraint holds.
    (Guesses grown to 0.7 of the largest feasible size, the best of eight, ended in
    worse optima or none: planar3 cond 255 against 70.8 from this one, and on the UR5
    with joint friction SLSQP stalled at the first guess.)"""
    n, K = problem.n, problem.K
    rng = np.random.default_rng(seed)
    ranges = np.array([(lim[1] - lim[0]) if lim else 2.0 for lim in
                       (j.get("position_limits") for j in problem.pkg.manifest["joints"])])
    amp = 0.1 * np.minimum(ranges, 2.0)[:, None] / np.arange(1, K + 1)[None, :]
    center = np.array(base.q0, float)
    for i, (lo, hi) in problem.pos:  # inside the margins, where the start pose is not
        pad = 2 * POSITION_MARGIN * (hi - lo)
        center[i] = min(max(center[i], lo + pad), hi - pad)
    S = amp * rng.uniform(-1, 1, (n, K))
    C = amp * rng.uniform(-1, 1, (n, K))
    if K > 1:  # at rest at t = 0: the first harmonic balances the others
        k = np.arange(2, K + 1)
        S[:, 0] = -S[:, 1:] @ k
        C[:, 0] = -C[:, 1:] @ k ** 2
        S, C = S / K, C / K ** 2
    for _ in range(30):
        z = np.concatenate([center, S.ravel(), C.ravel()])
        if np.all(problem.constraints(z) >= 0):
            return z
        S, C = S / 2, C / 2
    raise RunnerError("no small motion about the base scenario's start pose keeps within "
                      "the joint, velocity and torque limits (does gravity alone exceed a "
                      "torque limit there?): start the base scenario elsewhere")


def _kappa(kernels: Kernels, q: np.ndarray, a_k: np.ndarray) -> np.ndarray:
    """cond_2 J(q; a_k) at each row of q."""
    jsv = np.linalg.svd(kernels["jacobian"](q, a_k), compute_uv=False)
    return jsv[:, 0] / np.maximum(jsv[:, -1], 1e-300)


def _kappa_max(pkg: Package, base: Scenario, kernels: Kernels) -> float:
    times = np.linspace(0.0, _period_of(base), 32, endpoint=False)
    q, _, _ = tracking_motion(pkg.plant, base.trajectory, base.q0, times)
    return KAPPA * float(np.max(_kappa(kernels, q, pkg.a_k_values)))


def _period_of(sc: Scenario) -> float:
    w = sc.trajectory.omega
    return min(sc.duration, 2 * math.pi / abs(w)) if w else sc.duration


def _within_limits(problem: _Problem, z: np.ndarray, z0: np.ndarray
                   ) -> tuple[np.ndarray, float]:
    """z, or the point nearest it on the way back to the first guess z0, where a fine
    grid is within every limit (between the design points a fast motion can cross a
    limit or pass a singular pose; shrinking about the centre alone does not help with
    the latter); and how far along the way it is (1: z itself)."""
    fine = copy.copy(problem)
    fine.times = np.linspace(0.0, problem.period, FINE, endpoint=False)
    fine._z = None  # its cache is of the design points
    step = 1.0
    for _ in range(80):
        zz = z0 + step * (z - z0)
        # the design points' own tolerance (the margins, 5 % of a range and half a
        # limit, absorb it)
        if np.all(fine.constraints(zz) >= -SLACK):
            return zz, step
        step *= 0.95
    if np.all(fine.constraints(z0) >= -SLACK):
        return z0, 0.0
    raise RunnerError("the design could not be brought within the limits on a fine grid: "
                      "use fewer harmonics or a longer period")


def design(pkg: Package, base: Scenario, harmonics: int = 5, period: float = 10.0,
           criterion: str = "cond", seed: int = 0, max_iterations: int = 200,
           progress: Callable[[int, float], None] | None = None,
           shares: tuple[float, float] = (VELOCITY_SHARE, TORQUE_SHARE),
           build_dir=None) -> Design:
    """The excitation of ``pkg`` about ``base``'s start pose (module docstring)."""
    from scipy.optimize import minimize

    if criterion not in CRITERIA:
        raise RunnerError(f"--criterion {criterion!r}: choose one of {', '.join(CRITERIA)}")
    if not isinstance(base.trajectory, Circle):
        raise RunnerError(f"{base.path}: the base scenario's trajectory is already a "
                          "Fourier series: excite from a scenario with a circle")
    kernels = Kernels(pkg, build_dir)
    problem = _Problem(pkg, kernels, base, harmonics, period, criterion,
                       _kappa_max(pkg, base, kernels), shares)
    z0 = _start(problem, base, seed)
    count, best = [0], [problem.objective(z0), z0]

    def step(z: np.ndarray) -> None:
        """Keeps the best feasible iterate: SLSQP may end on an infeasible one."""
        count[0] += 1
        z = problem.rest_projected(z)
        f = problem.objective(z)
        if f < best[0] and np.all(problem.constraints(z) >= -SLACK):
            best[:] = [f, z.copy()]
        if progress:
            progress(count[0], best[0])

    cons = [{"type": "ineq", "fun": problem.constraints}]
    if harmonics > 1:
        cons.append({"type": "eq", "fun": problem.at_rest})
    res = minimize(problem.objective, z0, method="SLSQP", constraints=cons,
                   options={"maxiter": max_iterations, "ftol": 1e-6}, callback=step)
    step(res.x)
    z = best[1]
    z, factor = _within_limits(problem, z, z0)
    base_times = np.arange(0.0, _period_of(base), base.ts)
    reps = max(1, int(round(period / _period_of(base))))
    bq = tracking_motion(pkg.plant, base.trajectory, base.q0, base_times)
    base_a = assess(kernels, pkg, *(np.tile(v, (reps, 1)) for v in bq))
    d = Design(problem.trajectory(z), criterion, int(res.nit), str(res.message), base_a,
               base_a, base_a, factor, np.zeros(0), np.zeros((0, pkg.n)),
               problem.objective(z0), problem.binding(best[1]))
    return rated(pkg, d, base.ts, kernels=kernels)


def rated(pkg: Package, d: Design, ts: float, factor: float = 1.0,
          kernels: Kernels | None = None) -> Design:
    """``d`` with its amplitudes times ``factor`` (about its centre), assessed on q_d
    and on the motion that tracks its x_d; the torque q_d takes, at ``ts``."""
    kernels = kernels or Kernels(pkg)
    tr = d.trajectory
    traj = Fourier(period=tr.period, center=tr.center, sine=factor * tr.sine,
                   cosine=factor * tr.cosine, plant=tr.plant, m=tr.m, axes=tr.axes)
    times = np.arange(0.0, traj.period, ts)
    q, q_dot, q_ddot = traj.joints(times)
    designed = assess(kernels, pkg, q, q_dot, q_ddot)
    tau = kernels["regressor_id"](q, q_dot, q_ddot) @ pkg.a_d_values
    realised = assess(kernels, pkg, *tracking_motion(pkg.plant, traj, q[0], times))
    return Design(traj, d.criterion, d.iterations, d.status, designed, realised, d.base,
                  d.shrunk * factor, times, tau, d.start, d.binding)
