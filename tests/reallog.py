"""A log as a real arm's own controller writes it, made from a package's model API (its
Newton-Euler inverse dynamics) for tests and bench/identify_real.py: a multi-sine
excitation sampled at jittered times (most steps near the period, some delayed by up
to nine periods), the joint torque through a torque sensor's first-order low-pass
with white noise, about 6 % of the torque samples stale (the sensor missed an update
and the log repeats its last value), q quantised like an encoder, q_dot measured with
noise. Written as a user's CSV; the held-out tail in a second one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class RealLog:
    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    tau: np.ndarray
    tau_true: np.ndarray  # the torque at each stamp, before the sensor


def motion(n: int, t: np.ndarray, seed: int, period: float = 10.0, harmonics: int = 5,
           amplitude: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, q_dot, q_ddot of a multi-sine per joint (harmonics of 1 / period, amplitudes
    falling as 1 / k, random phases), exactly, at times t."""
    rng = np.random.default_rng(seed)
    q, qd, qdd = (np.zeros((len(t), n)) for _ in range(3))
    for j in range(n):
        for k in range(1, harmonics + 1):
            w, ph = 2 * np.pi * k / period, rng.uniform(0, 2 * np.pi)
            amp = amplitude / k
            q[:, j] += amp * np.sin(w * t + ph)
            qd[:, j] += amp * w * np.cos(w * t + ph)
            qdd[:, j] -= amp * w * w * np.sin(w * t + ph)
    return q, qd, qdd


def jittered_times(seconds: float, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Stamps of a 'rate' Hz loop that runs late: steps of 0.7 to 1.3 periods, and one
    step in 500 delayed by 3 to 9 periods."""
    dt = 1.0 / rate
    steps = dt * rng.uniform(0.7, 1.3, int(seconds * rate * 1.1))
    late = rng.random(len(steps)) < 0.002
    steps[late] = dt * rng.uniform(3.0, 9.0, int(late.sum()))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    return t[t <= seconds]


def real_log(model, seconds: float = 21.0, rate: float = 1000.0, noise: float = 0.02,
             seed: int = 0, counts: int = 2 ** 18, sensor_hz: float = 200.0,
             stale: float = 0.06, q_dot_noise: float = 2e-3) -> RealLog:
    """The log (module docstring). noise: the torque sensor's white noise, of each
    joint's RMS torque; q_dot_noise: rad/s."""
    rng = np.random.default_rng(seed)
    t = jittered_times(seconds, rate, rng)
    q, qd, qdd = motion(model.n, t, seed)
    tau_true = model.inverse_dynamics(q, qd, qdd)
    sigma = noise * np.sqrt(np.mean(tau_true ** 2, axis=0))
    # the sensor: a first-order low-pass of (torque + white noise), stepped at the
    # stamps (its state carries over each step's length)
    alpha = 1.0 - np.exp(-2 * np.pi * sensor_hz * np.diff(t, prepend=t[0]))
    white = rng.normal(0.0, 1.0, tau_true.shape) * sigma * np.sqrt(rate / sensor_hz)
    tau = np.empty_like(tau_true)
    y = tau_true[0].copy()
    for k in range(len(t)):
        y = y + alpha[k] * (tau_true[k] + white[k] - y)
        tau[k] = y
    miss = np.flatnonzero(rng.random(len(t)) < stale)
    miss = miss[miss > 0]
    for k in miss:  # the log repeats the last value the sensor gave
        tau[k] = tau[k - 1]
    quantum = 2 * np.pi / counts
    return RealLog(t, np.round(q / quantum) * quantum,
                   qd + rng.normal(0.0, q_dot_noise, qd.shape), tau, tau_true)


def write_csv(path: Path, log: RealLog, rows: slice = slice(None),
              names: dict[str, str] | None = None) -> Path:
    """The log's rows as a CSV: t, q1.., q_dot1.., tau1.. (or the names given for t,
    q, q_dot, tau: each name with the joint's number appended)."""
    names = {"t": "t", "q": "q", "q_dot": "q_dot", "tau": "tau", **(names or {})}
    n = log.q.shape[1]
    head = [names["t"]] + [f"{names[k]}{i + 1}" for k in ("q", "q_dot", "tau")
                           for i in range(n)]
    data = np.column_stack([log.t, log.q, log.q_dot, log.tau])[rows]
    path.write_text(",".join(head) + "\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                                      for r in data) + "\n")
    return path


def plain_csv(path: Path, t: np.ndarray, q: np.ndarray, tau: np.ndarray) -> Path:
    """t, q1..qn, tau1..taun as a user's CSV (every value to the last bit)."""
    n = q.shape[1]
    head = ["t"] + [f"q{i + 1}" for i in range(n)] + [f"tau{i + 1}" for i in range(n)]
    rows = np.column_stack([t, q, tau])
    path.write_text(",".join(head) + "\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                                      for r in rows) + "\n")
    return path


def split(log: RealLog, fit_seconds: float) -> tuple[slice, slice]:
    """The rows fitted (the first fit_seconds) and the held-out rest."""
    k = int(np.searchsorted(log.t, fit_seconds))
    return slice(0, k), slice(k, None)
