"""What a closed-loop run records, whichever loop runs it: the Log, the whole-run
statistics over every step, the recorder that keeps a long run's head, stride and tail,
and why a run stopped (a divergence is a finding, an interruption loses nothing)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..package import Package

FIELDS = ("t", "q", "q_dot", "x", "x_dot", "x_d", "tau", "flags", "a_d_hat", "a_k_hat", "s")
# with sensor noise or encoders, the log keeps what the sensors read beside the truth:
# q_sensed and q_dot_sensed (what the controller was given), tau_sensed (the applied
# torque through the scenario's torque-sensor noise)
SENSED = ("q", "q_dot", "tau")
PLANT_SIGNALS = ("contact_force",)  # N: the MuJoCo plant's table on the tool, per row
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
    # q_sensed, q_dot_sensed, tau_sensed; a plant's own signals (contact_force)
    sensed: dict = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        k = len(self.t) if self.step is not None else self.steps
        out = {name: getattr(self, name)[:k] for name in FIELDS}
        out.update({name: v[:k] for name, v in self.sensed.items()})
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
    sensed = {f"{k}_sensed": arrays.pop(f"{k}_sensed") for k in SENSED
              if f"{k}_sensed" in arrays}
    sensed.update({k: arrays.pop(k) for k in PLANT_SIGNALS if k in arrays})
    return Log(**arrays, a_d_hat=est[:, :p], a_k_hat=est[:, p:p + nk], s=est[:, p + nk:],
               sensed=sensed, **status)


def non_finite_reason(q, q_dot, x, x_dot, tau) -> str:
    """Why a step stopped the run: the first non-finite quantity, state before torque."""
    bad = _first_non_finite({"q": q, "q_dot": q_dot, "x": x, "x_dot": x_dot})
    return f"non-finite state: {bad}" if bad else \
        "non-finite torque: " + _first_non_finite({"tau": np.asarray(tau)})


