"""The closed loop: a controller stepped every Ts against a plant under zero-order hold.

One loop serves SIL (controller via ctypes), PIL and HIL (controller behind a link):
anything with ``step(t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d) -> (tau, flags)``
and ``snapshot() -> [a_d_hat, a_k_hat, s]`` is a controller; anything with
``(state, tau, ts) -> (state_next, x, x_dot)`` is a plant. The loop stops cleanly on
divergence (non-finite state, or the position error grown past the scenario's bound)
and on interruptions (SIGINT, SIGTERM, a lost link), and returns what it simulated: a
divergence is a finding and an interruption loses nothing, neither is a crash.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .package import Package, RunnerError
from .scenario import Scenario

FIELDS = ("t", "q", "q_dot", "x", "x_dot", "x_d", "tau", "flags", "a_d_hat", "a_k_hat", "s")
LONG_RUN_STEPS = 120_000  # beyond this (10 min at 5 ms) the log keeps a decimated middle
HEAD_SECONDS = TAIL_SECONDS = 10.0  # kept at full rate at both ends of a long run


@dataclass
class Log:
    """What a run recorded. Short runs keep every step. A long run keeps the first and
    last ``HEAD_SECONDS``/``TAIL_SECONDS`` at full rate and every ``stride``-th step in
    between (10 rows per second, so every whole second is kept), so memory and files stay
    small; ``step`` gives each kept row's step number. Whole-run statistics (mean error,
    peak torque, fault counts) are accumulated over every step, not over the kept rows.
    """

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    x_d: np.ndarray
    tau: np.ndarray
    flags: np.ndarray
    a_d_hat: np.ndarray
    a_k_hat: np.ndarray
    s: np.ndarray
    steps: int
    diverged: bool = False
    diverged_time: float | None = None
    diverged_reason: str = ""
    interrupted: str = ""  # why the run stopped early without diverging (SIGINT, link lost)
    exit_code: int = 0  # of an interruption: 130 SIGINT, 143 SIGTERM, 1 link lost
    step: np.ndarray | None = None  # step number of each kept row
    stride: int = 1
    stats: dict = field(default_factory=dict)  # over every step (see RunStats)
    extra: dict = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        k = len(self.t) if self.step is not None else self.steps
        out = {name: getattr(self, name)[:k] for name in FIELDS}
        if self.step is not None and self.stride > 1:
            out["step"] = self.step[:k]
        return out


class RunStats:
    """Accumulated over every step of a run, whatever the log keeps."""

    def __init__(self, n: int, fault_bits: list[tuple[str, int]]):
        self.count = 0
        self.sum_pos_err = 0.0
        self.max_tau = np.zeros(n)
        self.bits = fault_bits
        self.fault_steps = dict.fromkeys((b for _, b in fault_bits), 0)
        self.fault_first: dict[int, float] = {}

    def add(self, t: float, pos_err: float, tau: np.ndarray, flags: int) -> None:
        self.count += 1
        self.sum_pos_err += pos_err
        np.maximum(self.max_tau, np.abs(tau), out=self.max_tau)
        if flags:
            for _, bit in self.bits:
                if flags & bit:
                    self.fault_steps[bit] += 1
                    self.fault_first.setdefault(bit, t)

    def add_rows(self, t: np.ndarray, pos_err: np.ndarray, tau: np.ndarray,
                 flags: np.ndarray) -> None:
        """``add`` for many rows at once."""
        if not len(t):
            return
        self.count += len(t)
        # in step order, as ``add`` sums (accumulate is a running sum, not pairwise)
        self.sum_pos_err = float(np.add.accumulate(
            np.concatenate(([self.sum_pos_err], np.asarray(pos_err, float))))[-1])
        np.maximum(self.max_tau, np.abs(tau).max(axis=0), out=self.max_tau)
        for _, bit in self.bits:
            hit = (flags & bit) != 0
            if hit.any():
                self.fault_steps[bit] += int(hit.sum())
                self.fault_first.setdefault(bit, float(t[np.argmax(hit)]))

    def add_log_rows(self, arrays: dict[str, np.ndarray], pos: list[int] | np.ndarray) -> None:
        """``add_rows`` for a run's kept rows when they are every step."""
        self.add_rows(arrays["t"], np.linalg.norm((arrays["x"] - arrays["x_d"])[:, pos],
                                                  axis=1), arrays["tau"], arrays["flags"])

    @classmethod
    def of(cls, pkg: Package) -> RunStats:
        return cls(pkg.n, [(f["name"], f["bit"]) for f in pkg.manifest["controller"]["faults"]])

    def as_dict(self) -> dict:
        return {"steps": self.count,
                "mean_position_error": self.sum_pos_err / self.count if self.count else None,
                "max_torque": self.max_tau.tolist() if self.count else None,
                "faults": {name.lower(): {"steps": self.fault_steps[bit],
                                          "first_time": self.fault_first[bit]}
                           for name, bit in self.bits if self.fault_steps[bit]}}


class Interrupted(Exception):
    """A run stopped from outside: SIGINT (130), SIGTERM (143), a lost link (1)."""

    def __init__(self, reason: str, exit_code: int):
        self.reason, self.exit_code = reason, exit_code
        super().__init__(reason)


class Recorder:
    """Rows into a Log: kept rows (head, then every stride-th step) and a ring of the
    last steps at full rate, merged in step order when the run ends."""

    def __init__(self, steps: int, ts: float, sizes: dict[str, tuple]):
        self.stride = 1
        self.head = steps
        self.tail = 0
        if steps > LONG_RUN_STEPS:
            per_second = max(1, int(round(1.0 / ts)))
            self.stride = max(1, per_second // 10)
            self.head = int(round(HEAD_SECONDS / ts))
            self.tail = int(round(TAIL_SECONDS / ts))
        kept = self.head + (max(0, steps - self.head) + self.stride - 1) // self.stride + 1
        kept = min(kept, steps) if self.stride == 1 else kept
        self.main = {k: np.zeros((kept, *shape), dtype) for k, (shape, dtype) in sizes.items()}
        self.main_step = np.zeros(kept, np.int64)
        self.ring = {k: np.zeros((self.tail, *shape), dtype) for k, (shape, dtype) in
                     sizes.items()}
        self.ring_step = np.full(self.tail, -1, np.int64)
        self.rows = 0

    def slot(self, k: int) -> tuple[dict, int] | None:
        """Where step k's row goes in the kept rows, or None."""
        if k < self.head or (k - self.head) % self.stride == 0:
            i = self.rows
            self.rows += 1
            self.main_step[i] = k
            return self.main, i
        return None

    def add_rows(self, ks: np.ndarray, rows: dict[str, np.ndarray]) -> None:
        """``slot`` and ``ring_slot`` for consecutive steps ``ks`` at once (the C loop's
        chunks): the same rows end up in the same places."""
        keep = (ks < self.head) | ((ks - self.head) % self.stride == 0)
        i = self.rows + np.arange(int(keep.sum()))
        self.main_step[i] = ks[keep]
        for k, v in rows.items():
            self.main[k][i] = v[keep]
        self.rows += len(i)
        if self.tail:
            last = slice(max(0, len(ks) - self.tail), len(ks))  # later steps overwrite
            j = ks[last] % self.tail
            self.ring_step[j] = ks[last]
            for k, v in rows.items():
                self.ring[k][j] = v[last]

    def ring_slot(self, k: int) -> tuple[dict, int] | None:
        if not self.tail:
            return None
        i = k % self.tail
        self.ring_step[i] = k
        return self.ring, i

    def merged(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        steps = self.main_step[:self.rows]
        arrays = {k: v[:self.rows] for k, v in self.main.items()}
        if self.tail:
            extra = (self.ring_step >= 0) & ~np.isin(self.ring_step, steps)
            if extra.any():
                steps = np.concatenate([steps, self.ring_step[extra]])
                order = np.argsort(steps, kind="stable")
                steps = steps[order]
                arrays = {k: np.concatenate([v, self.ring[k][extra]])[order]
                          for k, v in arrays.items()}
        return arrays, steps


def position_axes(pkg: Package) -> list[int]:
    """Task coordinates that are positions (x, y, z), as opposed to angles."""
    return [i for i, t in enumerate(pkg.manifest["task"]) if t in ("x", "y", "z")]


# The plant's explicit Runge-Kutta methods by order: the manifest part that holds each,
# the longest step each may take and its forward-dynamics evaluations per step
# (docs/controllers.md, "The plant")
PART = {4: "substep", 5: "substep_rk5", 6: "substep_rk6"}
MAX_STEP = {4: 5e-4, 5: 1.25e-3, 6: 2.5e-3}  # s
STAGES = {4: 4, 5: 6, 6: 7}


def plant_substeps(ts: float, order: int = 4) -> int:
    """Steps per period of the method of ``order``: the fewest with h = ts / N within its
    MAX_STEP (RK4: 10 at 5 ms, 2 at 1 kHz, 1 from 2 kHz up); the period is split evenly
    so the torque stays held."""
    return max(1, math.ceil(ts / MAX_STEP[order] - 1e-9))


def plant_integration(pkg: Package, ts: float) -> tuple[int, int]:
    """(order, substeps) of the plant over one period: of RK4 in steps <= 0.5 ms,
    Dormand and Prince's fifth-order method in steps <= 1.25 ms and Butcher's sixth-order
    method in steps <= 2.5 ms (each at least as accurate as RK4 at its rule;
    tests/runner/test_plant_integration.py), the one with the fewest forward-dynamics
    evaluations per period, the lower order on a tie. The higher orders only for a
    package that has their kernels and a plant without Coulomb friction: sign(q_dot) is
    discontinuous, so a high order buys nothing and the shorter step resolves the
    velocity's sign changes more finely."""
    plant = pkg.manifest["plant_step"]
    parts = plant.get("parts", {})
    orders = [4]
    if plant.get("coulomb_friction") is False:
        orders += [o for o in (5, 6) if PART[o] in parts]
    order = min(orders, key=lambda o: (STAGES[o] * plant_substeps(ts, o), o))
    return order, plant_substeps(ts, order)


class Integration:
    """``plant_integration`` of one package, remembered per period: a loop asks every
    period, and the rule takes a few microseconds against a Python period's tens."""

    def __init__(self, pkg: Package):
        self.pkg, self.known = pkg, {}

    def __call__(self, ts: float) -> tuple[int, int]:
        if ts not in self.known:
            self.known[ts] = plant_integration(self.pkg, ts)
        return self.known[ts]


class PythonPlant:
    """plant.py's step and sensors: the readable reference path, with the method and
    substeps of ``plant_integration``."""

    def __init__(self, pkg: Package, payload_delta: float = 0.0):
        self.plant, self.payload_delta = pkg.plant, payload_delta
        self.integration = Integration(pkg)

    def __call__(self, state, tau, ts):
        p = self.plant
        order, substeps = self.integration(ts)
        nxt = p.step(state, tau, ts, substeps=substeps, payload_delta=self.payload_delta,
                     order=order)
        q, qd = nxt[: p.N], nxt[p.N:]
        return nxt, p.fk(q), p.jacobian(q) @ qd


class Sensors:
    """Measurement model: true values, plus Gaussian noise and encoder quantisation."""

    def __init__(self, scenario: Scenario):
        opts = scenario.plant
        self.noise = opts.noise
        self.rng = np.random.default_rng(opts.seed)
        self.quantum = 2 * math.pi / opts.encoder_counts if opts.encoder_counts else None
        self.active = bool(self.quantum or any(self.noise.values()))

    def __call__(self, q, q_dot, x, x_dot):
        if self.quantum:
            q = np.round(q / self.quantum) * self.quantum
        if self.noise:
            out = []
            for name, v in (("q", q), ("q_dot", q_dot), ("x", x), ("x_dot", x_dot)):
                std = self.noise.get(name, 0.0)
                out.append(v + self.rng.normal(0.0, std, v.shape) if std else v)
            return tuple(out)
        return q, q_dot, x, x_dot


def _first_non_finite(named: dict[str, np.ndarray]) -> str:
    for name, v in named.items():
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            return f"{name}[{bad[0]}] = {v[bad[0]]}"
    return ""


def growth_reason(err: float, err0: float, bound: float) -> str:
    """Why a step stopped the run: the position error grown past stop.position_error."""
    return (f"position error {err:.3g} m, {err - err0:.3g} m above its value at t = 0, "
            f"> {bound} m (stop.position_error)")


def make_log(arrays: dict[str, np.ndarray], p: int, nk: int, **status) -> Log:
    """A Log from the recorded rows; ``est`` holds [a_d_hat, a_k_hat, s] per row."""
    arrays = dict(arrays)
    est = arrays.pop("est")
    return Log(**arrays, a_d_hat=est[:, :p], a_k_hat=est[:, p:p + nk], s=est[:, p + nk:],
               **status)


def non_finite_reason(q, q_dot, x, x_dot, tau) -> str:
    """Why a step stopped the run: the first non-finite quantity, state before torque."""
    bad = _first_non_finite({"q": q, "q_dot": q_dot, "x": x, "x_dot": x_dot})
    return f"non-finite state: {bad}" if bad else \
        "non-finite torque: " + _first_non_finite({"tau": np.asarray(tau)})


def run(pkg: Package, scenario: Scenario, controller, plant: Callable, duration: float,
        progress: Callable[[int], None] | None = None,
        measurement_hook: Callable | None = None) -> Log:
    """Run ``duration`` seconds; ``measurement_hook(k, signals) -> signals`` injects faults.

    The run ends early, and the log keeps everything up to there, on divergence (a
    non-finite state or torque: the last row is then the last finite state; or the
    position error grown past ``stop.position_error`` beyond its value at t = 0), and on
    an interruption (SIGINT, SIGTERM, a lost link: ``Interrupted``)."""
    n, m = pkg.n, pkg.m
    ts = scenario.ts
    steps = int(round(duration / ts))
    nk, p = len(pkg.a_k_names), len(pkg.a_d_names)
    sizes = {"t": ((), float), "q": ((n,), float), "q_dot": ((n,), float),
             "x": ((m,), float), "x_dot": ((m,), float), "x_d": ((m,), float),
             "tau": ((n,), float), "flags": ((), np.uint16), "est": ((p + nk + n,), float)}
    rec = Recorder(steps, ts, sizes)
    stats = RunStats.of(pkg)
    pos = position_axes(pkg)
    sensors = Sensors(scenario)
    state = np.concatenate([scenario.q0, scenario.q_dot0])
    _, x, x_dot = plant(state, np.zeros(n), 0.0)  # sensors at t = 0 (a zero-length step)
    torque_limits = scenario.plant.torque_limits
    diverged, div_time, reason, interrupted, code = False, None, "", "", 0
    err0 = None
    done = 0
    full = rec.stride == 1 and not rec.tail  # every step kept: write rows in place
    main = rec.main
    T, Q, QD, X, XD, XDES = main["t"], main["q"], main["q_dot"], main["x"], main["x_dot"], \
        main["x_d"]
    TAU, FLAGS, EST = main["tau"], main["flags"], main["est"]
    try:
        for k in range(steps):
            t = k * ts
            q, q_dot = state[:n], state[n:]
            x_d, x_dot_d, x_ddot_d = scenario.trajectory(t)
            meas = sensors(q, q_dot, x, x_dot) if sensors.active else (q, q_dot, x, x_dot)
            signals = (t, *meas, x_d, x_dot_d, x_ddot_d)
            if measurement_hook is not None:
                signals = measurement_hook(k, signals)
            tau, flags = controller.step(*signals)
            if torque_limits is not None:  # the actuator's own limit, whatever the controller
                tau = np.clip(tau, -torque_limits, torque_limits)
            # one scalar test per step: a sum is finite only if every term is
            if not math.isfinite(float(state.sum()) + float(x_dot.sum()) + float(tau.sum())):
                diverged, div_time = True, t
                reason = non_finite_reason(q, q_dot, x, x_dot, tau)
                break
            err = math.sqrt(sum((x[i] - x_d[i]) ** 2 for i in pos))
            if full:
                T[k], Q[k], QD[k], X[k], XD[k], XDES[k] = t, q, q_dot, x, x_dot, x_d
                TAU[k], FLAGS[k], EST[k] = tau, flags, controller.snapshot()
                rec.rows = k + 1
            else:
                est = controller.snapshot()
                for where in (rec.slot(k), rec.ring_slot(k)):
                    if where is not None:
                        arr, i = where
                        arr["t"][i], arr["q"][i], arr["q_dot"][i] = t, q, q_dot
                        arr["x"][i], arr["x_dot"][i], arr["x_d"][i] = x, x_dot, x_d
                        arr["tau"][i], arr["flags"][i], arr["est"][i] = tau, flags, est
                stats.add(t, err, tau, flags)
            done = k + 1
            err0 = err if err0 is None else err0
            # growth from the start: a start far from the path is not a divergence
            if err - err0 > scenario.stop_position_error:
                diverged, div_time = True, t
                reason = growth_reason(err, err0, scenario.stop_position_error)
                break
            state, x, x_dot = plant(state, np.asarray(tau, float), ts)
            if progress is not None and (k + 1) % 100 == 0:
                progress(100)
    except KeyboardInterrupt:
        interrupted, code = "interrupted by SIGINT (Ctrl-C)", 130
    except Interrupted as exc:
        interrupted, code = exc.reason, exc.exit_code
    except RunnerError as exc:  # a lost link, a dead firmware: keep what was simulated
        interrupted, code = f"stopped: {exc}", 1
    if full:
        rec.main_step[:rec.rows] = np.arange(rec.rows)
    arrays, kept = rec.merged()
    if full:  # every row is there: the whole-run statistics from them at once
        stats.add_log_rows(arrays, pos)
    return make_log(arrays, p, nk, steps=done, diverged=diverged, diverged_time=div_time,
                    diverged_reason=reason, interrupted=interrupted, exit_code=code,
                    step=kept, stride=rec.stride, stats=stats.as_dict())
