"""Identification data: the samples of every source (sources.py), each filtered forwards
and backwards (zero phase) and differentiated for q_dot and q_ddot (filters.py), and
decimated, with IV's reference motion where asked for (instruments.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError
from .filters import default_cutoff, lowpass, noise_correlation, rates
from .instruments import run_reference
from .sources import checked, from_csv, from_mat, from_run

# parallel filtering: q is filtered at Q_FACTOR times the cutoff (at most Q_LIMIT of the
# sampling rate) for the regressor, whose columns then go through tau's filter
Q_FACTOR, Q_LIMIT = 3.0, 0.4


@dataclass
class FullRate:
    """One source's states at every sample (q filtered at its own, higher cutoff), for
    the regressor's parallel filtering (solve.regressor): H at every sample, each column
    through tau's filter (``cutoff``), then the kept samples."""

    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    fs: float
    cutoff: float
    keep: slice


@dataclass
class Samples:
    """What identification reads: one row per sample."""

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    tau: np.ndarray
    sources: list[str]
    # the reference motion (q, q_dot, q_ddot) at the same times, for IV; None unless asked
    reference: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    # per source: the cutoff (Hz) and decimation step it was read with, and which
    # signals: "sensed" (a run's sensors), "simulated" (a run without sensor models:
    # the plant's exact state) or "file"
    filtering: list[tuple[float, int, str]] = field(default_factory=list)
    # per source: its number of kept samples and the correlation of white noise, once
    # filtered, from one kept sample to the k-th next (noise_correlation; [1.0] when
    # unknown: taken as white)
    correlation: list[tuple[int, np.ndarray]] = field(default_factory=list)
    # per source, for the regressor's parallel filtering; empty: H at the kept samples'
    # q, q_dot, q_ddot as they are (samples made by hand)
    full: list[FullRate] = field(default_factory=list)

    @property
    def count(self) -> int:
        return len(self.t)


def load_samples(sources: list[Path], pkg: Package, cutoff: float | None = None,
                 decimate: int | None = None, reference: bool = False) -> Samples:
    """The samples of every source, each filtered (cutoff Hz; default_cutoff's) and
    differentiated on its own, then decimated and stacked.

    Decimation (default: by fs / (2 cutoff), Gautier's parallel decimation) keeps about
    one sample per filter correlation time; what correlation of the filtered noise is
    left between kept samples (noise_correlation) the fits' standard deviations take
    into account (ignored, they came out 2.2 times too small without decimating at fs /
    cutoff = 10, 5 % small with it)."""
    if decimate is not None and decimate < 1:
        raise RunnerError("--decimate must be at least 1")
    try:
        import scipy.signal  # noqa: F401
    except ImportError:
        raise RunnerError("identify filters with SciPy: pip install scipy") from None
    parts, filtering, correlation, full = [], [], [], []
    for src in sources:
        src = Path(src)
        q_ref = summary = None
        read = "file"
        if src.is_dir():
            t, q, q_dot, tau, summary, read = from_run(src, pkg)
        elif src.is_file() and src.suffix.lower() == ".mat":
            t, q, q_dot, tau, q_ref = from_mat(src, pkg.n, reference)
        elif src.is_file():
            t, q, q_dot, tau, q_ref = from_csv(src, pkg.n, reference)
        else:
            raise RunnerError(f"{src}: no such run folder, CSV or .mat file")
        cols = {"q": q, "tau": tau, **({"q_dot": q_dot} if q_dot is not None else {}),
                **({"q_ref": q_ref} if q_ref is not None else {})}
        checked(str(src), np.asarray(t, float), cols)
        fs = 1.0 / float(np.median(np.diff(t)))
        fc = cutoff or default_cutoff(q, fs)
        if not 0 < fc < fs / 2:
            raise RunnerError(f"--cutoff {fc:g} Hz: between 0 and half the sampling rate "
                              f"({fs / 2:g} Hz) of {src}")
        # parallel filtering (Gautier's): the regressor of q filtered well above the
        # cutoff, each of its columns then through tau's filter, so both sides of tau =
        # H a go through the same linear filter. H of q filtered at the cutoff itself
        # misses what the filter does to products of the motion (the UR5's excitation:
        # 0.1-0.6 of the filtered torque noise per joint, which the WLS weights took for
        # noise; 0.01-0.08 this way, exact q)
        fq = max(fc, min(Q_FACTOR * fc, Q_LIMIT * fs))
        with np.errstate(all="ignore"):  # values near 1e308 overflow: refused just below
            qf, qdf, qddf = rates(q, t, fs, fq, q_dot)
            tauf = lowpass(tau, fs, fc)
        if not all(np.all(np.isfinite(v)) for v in (qf, qdf, qddf, tauf)):
            raise RunnerError(f"{src}: q or tau overflow when filtered and differentiated "
                              "(values near 1e308?): give them in SI units (rad, m, N m)")
        # the filters' edges ring: drop a few time constants at each end
        edge = min(len(t) // 4, int(math.ceil(2 * fs / fc)))
        step = decimate or max(1, int(round(fs / (2 * fc))))
        filtering.append((float(fc), int(step), read))
        keep = slice(edge, len(t) - edge, step)
        correlation.append((len(t[keep]), noise_correlation(fs, fc, step)))
        ref = ()
        if reference and q_ref is not None:
            ref = tuple(v[keep] for v in rates(q_ref, t, fs, fc))
        elif reference:
            ref = run_reference(src, summary, pkg, t[keep])
        full.append(FullRate(qf, qdf, qddf, fs, float(fc), keep))
        parts.append((t[keep], qf[keep], qdf[keep], qddf[keep], tauf[keep], *ref))
    t, q, qd, qdd, tau = (np.concatenate([p[i] for p in parts]) for i in range(5))
    ref = tuple(np.concatenate([p[i] for p in parts]) for i in range(5, 8)) \
        if reference else None
    return Samples(t, q, qd, qdd, tau, [str(s) for s in sources], ref, filtering,
                   correlation, full)
