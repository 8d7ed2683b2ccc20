"""Samples near rest left out of the fit, joint by joint (``--min-speed``): where a
joint is nearly still, the sign(q_dot) of a Coulomb friction model describes neither a
joint that sticks nor one that creeps, and its rows bias the fit (a wrist still in 36 %
of the samples: its Coulomb 22 % low, its viscous 41 % high, 57 of 59 parameters past
three deviations). A joint whose package friction is smooth at rest (coulomb_width, or
no Coulomb term) needs none of this, and by default keeps every sample.
"""

from __future__ import annotations

import numpy as np

from ..bind import Kernels
from ..package import Package, RunnerError

BINS, MISFIT = 20, 1.5  # from_residuals: speed bins, and how much worse a slow one fits
PROBE = 1e-9  # rad/s: F(+PROBE) - F(-PROBE) shows a sign(q_dot) in the friction


def stepped_at_rest(pkg: Package, build_dir=None) -> np.ndarray:
    """Per joint, whether the package's friction F(q_dot) jumps at q_dot = 0 (a
    sign(q_dot) Coulomb term), read off its compiled friction kernel."""
    F = Kernels(pkg, build_dir)["friction"]
    eye = np.eye(pkg.n) * PROBE
    jump = np.array([F(e)[j] - F(-e)[j] for j, e in enumerate(eye)])
    size = np.abs(np.asarray(pkg.a_d_values)).max(initial=1.0)
    return np.abs(jump) > 1e-9 * max(size, 1.0)


def given_speeds(n: int, given: list[float]) -> np.ndarray:
    """--min-speed's numbers: one for every joint, or one per joint."""
    if len(given) not in (1, n):
        raise RunnerError(f"--min-speed: one speed, or {n} (one per joint), not "
                          f"{len(given)}")
    v = np.array(given * n if len(given) == 1 else given, float)
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise RunnerError("--min-speed: speeds are finite and >= 0 (rad/s, m/s)")
    return v


def from_residuals(q_dot: np.ndarray, r: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """The default: per joint whose friction has a sign(q_dot), the speed under which a
    fit to every sample misfits that joint's torque: its samples in BINS bins of equal
    count by |q_dot|, and the upper edge of the slowest bins, in a row from rest, whose
    residual RMS is over MISFIT times the median bin's of the faster half. 0 for the
    others, and where the slow samples fit as well as the rest (a sign model that is
    right, or a joint that is never slow)."""
    out = np.zeros(q_dot.shape[1])
    for j in np.flatnonzero(sign):
        speed = np.abs(q_dot[:, j])
        order = np.argsort(speed)
        bins = np.array_split(order, BINS)
        rms = np.array([np.sqrt(np.mean(r[b, j] ** 2)) if len(b) else 0.0 for b in bins])
        base = float(np.median(rms[BINS // 2:]))
        k = 0
        while k < BINS // 2 and rms[k] > MISFIT * base:
            k += 1
        if k:
            out[j] = float(speed[bins[k - 1]].max())
    return out


def at_rest(q_dot: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(count, n): the rows left out."""
    return np.abs(q_dot) < v[None, :]
