"""Identification data: the segments of every source (records.py), each filtered
forwards and backwards (zero phase) and differentiated for q_dot and q_ddot
(filters.py), and decimated, with IV's reference motion where asked for
(instruments.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError
from .filters import lowpass, noise_correlation, rates
from .instruments import run_reference
from .logs import Segment
from .records import Recorded
from .samples import FullRate, Samples

# parallel filtering: q is filtered at Q_FACTOR times the cutoff (at most Q_LIMIT of the
# sampling rate) for the regressor, whose columns then go through tau's filter
Q_FACTOR, Q_LIMIT = 3.0, 0.4


def filtered(records: list[Recorded], pkg: Package, cutoff: float,
             decimate: int | None = None, reference: bool = False) -> Samples:
    """The samples of every source's segments, each filtered (cutoff Hz) and
    differentiated on its own, then decimated and stacked.

    Decimation (default: by fs / (2 cutoff), Gautier's parallel decimation) keeps about
    one sample per filter correlation time; what correlation of the filtered noise is
    left between kept samples (noise_correlation) the fits' standard deviations take
    into account (ignored, they came out 2.2 times too small without decimating at fs /
    cutoff = 10, 5 % small with it)."""
    if decimate is not None and decimate < 1:
        raise RunnerError("--decimate must be at least 1")
    parts, filtering, correlation, full = [], [], [], []
    for rec in records:
        fs, fc = rec.fs, float(cutoff)
        if not 0 < fc < fs / 2:
            raise RunnerError(f"--cutoff {fc:g} Hz: between 0 and half the sampling rate "
                              f"({fs / 2:g} Hz) of {rec.name}")
        step = decimate or max(1, int(round(fs / (2 * fc))))
        filtering.append((fc, int(step), rec.read))
        for seg in rec.segments:
            part, rate = _segment(rec, seg, pkg, fc, step, reference)
            parts.append(part)
            full.append(rate)
            correlation.append((len(part[0]), noise_correlation(fs, fc, step)))
    t, q, qd, qdd, tau = (np.concatenate([p[i] for p in parts]) for i in range(5))
    ref = tuple(np.concatenate([p[i] for p in parts]) for i in range(5, 8)) \
        if reference else None
    return Samples(t, q, qd, qdd, tau, [r.name for r in records], ref, filtering,
                   correlation, full)


def _segment(rec: Recorded, seg: Segment, pkg: Package, fc: float, step: int,
             reference: bool) -> tuple[tuple, FullRate]:
    """One segment's kept samples (t, q, q_dot, q_ddot, tau and IV's reference) and its
    states at every sample (parallel filtering)."""
    t, fs, c = seg.t, rec.fs, seg.cols
    # parallel filtering (Gautier's): the regressor of q filtered well above the
    # cutoff, each of its columns then through tau's filter, so both sides of tau =
    # H a go through the same linear filter. H of q filtered at the cutoff itself
    # misses what the filter does to products of the motion (the UR5's excitation:
    # 0.1-0.6 of the filtered torque noise per joint, which the WLS weights took for
    # noise; 0.01-0.08 this way, exact q)
    fq = max(fc, min(Q_FACTOR * fc, Q_LIMIT * fs))
    with np.errstate(all="ignore"):  # values near 1e308 overflow: refused just below
        qf, qdf, qddf = rates(c["q"], t, fs, fq, c.get("q_dot"))
        tauf = lowpass(c["tau"], fs, fc)
    if not all(np.all(np.isfinite(v)) for v in (qf, qdf, qddf, tauf)):
        raise RunnerError(f"{rec.name}: q or tau overflow when filtered and differentiated "
                          "(values near 1e308?): give them in SI units (rad, m, N m)")
    # the filters' edges ring: drop a few time constants at each end
    edge = min(len(t) // 4, int(math.ceil(2 * fs / fc)))
    keep = slice(edge, len(t) - edge, step)
    ref = ()
    if reference and "q_ref" in c:
        ref = tuple(v[keep] for v in rates(c["q_ref"], t, fs, fc))
    elif reference:
        ref = run_reference(Path(rec.name), rec.summary, pkg, t[keep])
    return ((t[keep], qf[keep], qdf[keep], qddf[keep], tauf[keep], *ref),
            FullRate(qf, qdf, qddf, fs, fc, keep))
