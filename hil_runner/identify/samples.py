"""What identification reads: the samples of every source, filtered, differentiated and
decimated (data.py makes them), with what the fits' standard deviations need to know of
the filters (the noise's correlation between kept samples) and, per source, the states
at every sample for the regressor's parallel filtering (per segment: a source, or a
stretch of one between gaps)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
    # per segment (a source, or a stretch of one between gaps): its number of kept
    # samples and the correlation of white noise, once filtered, from one kept sample to
    # the k-th next (noise_correlation; [1.0] when unknown: taken as white)
    correlation: list[tuple[int, np.ndarray]] = field(default_factory=list)
    # per segment, for the regressor's parallel filtering; empty: H at the kept samples'
    # q, q_dot, q_ddot as they are (samples made by hand)
    full: list[FullRate] = field(default_factory=list)
    # how the cutoff was chosen (cutoff.Choice) and each source's sampling as found
    # (logs.LogReport); None and empty for samples made by hand
    choice: object | None = None
    logs: list = field(default_factory=list)

    @property
    def count(self) -> int:
        return len(self.t)
