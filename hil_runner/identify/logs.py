"""A real arm's log made fit for the filters, which need one fixed rate: its nominal
rate detected, duplicated time stamps dropped, stale samples (a sensor that did not
update repeats its last value) treated as missing, the log split at gaps into segments
filtered apart (never interpolated across), and each segment resampled onto the nominal
rate's grid by linear interpolation where its sampling is uneven. What was found and
done is reported (identified.yaml's ``logs``, the console).

Linear interpolation at a 1 kHz log of a motion under 10 Hz errs by at most
(dt w)^2 / 8 of the signal: 5e-6 of it, far below any sensor's noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..package import RunnerError

GAP_PERIODS = 5.0  # a step longer than this many nominal periods may split the log...
BRIDGED = 1e-3  # ...if linear interpolation across it errs by more than this of the motion
EVEN = 1e-3  # every step within this share of the nominal one: taken as evenly sampled
STALE_RUN = 3  # at most this many repeats in a row are a stale sensor; more: a held value
MIN_SEGMENT = 64  # samples; shorter segments between gaps are left out (and reported)
HOW = "linear interpolation onto the nominal grid"


@dataclass
class Segment:
    """A stretch of a log at one fixed rate: t (N,) and each column (N, n)."""

    t: np.ndarray
    cols: dict[str, np.ndarray]


@dataclass
class LogReport:
    """What a log's sampling was, and what was done to make it regular."""

    rate_hz: float  # the nominal rate: 1 / the median step
    steps: tuple[float, float]  # the shortest and longest step between samples (s)
    jitter: float  # the steps' standard deviation, of the nominal step
    resampled: bool
    duplicates: int = 0  # rows with the previous row's time stamp, dropped
    stale: dict[str, list[int]] = field(default_factory=dict)  # per column, per joint
    gaps: list[tuple[float, float]] = field(default_factory=list)  # (from, to) s
    dropped: list[tuple[float, float]] = field(default_factory=list)  # short segments
    segments: int = 1
    gap_s: float = 0.0  # a step longer than this is a gap (gap_length)
    band_hz: float = 0.0  # the band of 99 % of q's power (motion_band)
    velocity: str = "read"  # q_dot read from the source, or "differentiated" from q

    @property
    def clean(self) -> bool:
        return not (self.resampled or self.duplicates or self.gaps or self.dropped
                    or any(any(c) for c in self.stale.values()) or self.velocity != "read")

    def sentence(self) -> str:
        """One line for the console."""
        parts = [f"{self.rate_hz:.6g} Hz nominal (steps {1e3 * self.steps[0]:.3g} to "
                 f"{1e3 * self.steps[1]:.3g} ms, jitter {100 * self.jitter:.2g} %)"]
        if self.resampled:
            parts.append(f"resampled by {HOW}")
        if self.duplicates:
            parts.append(f"{self.duplicates} repeated time stamps dropped")
        for name, counts in self.stale.items():
            if any(counts):
                parts.append(f"stale {name} samples taken as missing: "
                             + ", ".join(str(c) for c in counts) + " per joint")
        if self.gaps:
            parts.append(f"{len(self.gaps)} gap(s) over {1e3 * self.gap_s:.3g} ms "
                         f"({', '.join(f'{a:.4g}-{b:.4g} s' for a, b in self.gaps[:4])}"
                         f"{' ...' if len(self.gaps) > 4 else ''}): {self.segments} "
                         "segments filtered apart")
        if self.dropped:
            parts.append(f"{len(self.dropped)} segment(s) under {MIN_SEGMENT} samples "
                         "left out")
        if self.velocity != "read":
            parts.append("q_dot differentiated from q (no velocity sensor)")
        return "; ".join(parts)

    def yaml(self, indent: str) -> list[str]:
        """identified.yaml's lines for this log (a mapping, at ``indent``)."""
        out = [f"{indent}rate_hz: {self.rate_hz:.6g}",
               f"{indent}steps_s: [{self.steps[0]:.6g}, {self.steps[1]:.6g}]",
               f"{indent}jitter: {self.jitter:.3g}   # the steps' deviation, of the "
               "nominal step",
               f"{indent}resampled: {HOW if self.resampled else 'no (evenly sampled)'}",
               f"{indent}duplicate_stamps: {self.duplicates}",
               f"{indent}stale: {{" + ", ".join(f"{k}: {v}" for k, v in self.stale.items())
               + "}   # repeated samples per joint, taken as missing",
               f"{indent}motion_band_hz: {self.band_hz:.4g}   # 99 % of q's power",
               f"{indent}gap_over_s: {self.gap_s:.6g}   # a longer step splits the log",
               f"{indent}gaps_s: [" + ", ".join(f"[{a:.6g}, {b:.6g}]" for a, b in self.gaps)
               + "]",
               f"{indent}segments: {self.segments}",
               f"{indent}q_dot: {self.velocity}"]
        if self.dropped:
            out.append(f"{indent}left_out_s: [" + ", ".join(f"[{a:.6g}, {b:.6g}]"
                                                         for a, b in self.dropped) + "]")
        return out


def stale_mask(x: np.ndarray) -> np.ndarray:
    """(N, n) True where a sample repeats its predecessor exactly within a run of at
    most STALE_RUN repeats: a sensor that missed an update. Longer runs are a value
    really held (a torque at its limit, a joint at rest on a quantised sensor)."""
    same = np.zeros(x.shape, bool)
    same[1:] = x[1:] == x[:-1]
    out = np.zeros_like(same)
    for j in range(x.shape[1]):
        s = same[:, j]
        if not s.any():
            continue
        # the runs of True: starts and ends
        d = np.diff(np.concatenate([[0], s.view(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        for a, b in zip(starts, ends, strict=True):
            if b - a <= STALE_RUN:
                out[a:b, j] = True
    return out


def motion_band(t: np.ndarray, q: np.ndarray, step: float) -> float:
    """The band (Hz) that holds 99 % of q's power (Hann-windowed), on q interpolated
    onto the nominal grid as it comes."""
    from .filters import motion_bandwidth

    grid = t[0] + step * np.arange(int((t[-1] - t[0]) / step) + 1)
    even = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])
    return motion_bandwidth(even, 1.0 / step, 0.99, window=True)


def gap_length(band: float, step: float) -> float:
    """The longest step the log is interpolated across: GAP_PERIODS periods, or longer
    where the motion is slow enough that linear interpolation over the step errs by at
    most BRIDGED of it ((pi f g)^2 / 2 for a sine of f Hz over g s; f: motion_band).
    Splitting at every delayed sample of a late-running 1 kHz loop (one in 750 steps of
    5-9 ms) left segments of 0.75 s, whose filter edges cost most of the data."""
    return max(GAP_PERIODS * step, math.sqrt(2 * BRIDGED) / (math.pi * max(band, 1e-9)))


def regular(name: str, t: np.ndarray, cols: dict[str, np.ndarray],
            stale: tuple[str, ...] = ("tau",)) -> tuple[list[Segment], LogReport]:
    """The log's segments at its nominal rate, and the report (module docstring). t
    must increase (repeated stamps aside); ``stale``: the columns whose repeated samples
    are a sensor's missed updates."""
    t = np.asarray(t, float)
    dt = np.diff(t)
    if np.any(dt < 0):
        i = int(np.flatnonzero(dt < 0)[0])
        raise RunnerError(f"{name}: t does not increase at row {i + 2} ({t[i]:g} s, then "
                          f"{t[i + 1]:g} s): sort the samples by time")
    dup = np.concatenate([[False], dt == 0])
    if dup.any():
        keep = ~dup
        t, cols = t[keep], {k: v[keep] for k, v in cols.items()}
        dt = np.diff(t)
    if len(t) < 8:
        raise RunnerError(f"{name}: {len(t)} distinct time stamps: identification needs "
                          "thousands, over a motion that excites every parameter")
    step = float(np.median(dt))
    missing = {k: stale_mask(cols[k]) for k in stale if k in cols}
    report = LogReport(1.0 / step, (float(dt.min()), float(dt.max())),
                       float(np.std(dt) / step), False, int(dup.sum()),
                       {k: [int(c) for c in m.sum(axis=0)] for k, m in missing.items()})
    report.band_hz = motion_band(t, cols["q"], step)
    report.gap_s = gap_length(report.band_hz, step)
    cuts = np.flatnonzero(dt > report.gap_s)
    report.gaps = [(float(t[i]), float(t[i + 1])) for i in cuts]
    bounds = [0, *(cuts + 1), len(t)]
    segments = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if b - a < MIN_SEGMENT:
            report.dropped.append((float(t[a]), float(t[b - 1])))
            continue
        seg_t = t[a:b]
        seg = {k: v[a:b] for k, v in cols.items()}
        holes = {k: m[a:b] for k, m in missing.items() if m[a:b].any()}
        if np.all(np.abs(np.diff(seg_t) - step) <= EVEN * step) and not holes:
            segments.append(Segment(seg_t, seg))
            continue
        report.resampled = True
        grid = seg_t[0] + step * np.arange(int(np.floor((seg_t[-1] - seg_t[0]) / step
                                                        + 1e-9)) + 1)
        out = {}
        for k, v in seg.items():
            hole = holes.get(k, np.zeros(v.shape, bool))
            out[k] = np.column_stack([np.interp(grid, seg_t[~hole[:, j]], v[~hole[:, j], j])
                                      for j in range(v.shape[1])])
        segments.append(Segment(grid, out))
    report.segments = len(segments)
    if not segments:
        raise RunnerError(f"{name}: no stretch of {MIN_SEGMENT} samples without a gap "
                          f"longer than {GAP_PERIODS:g} periods ({1e3 * step:.3g} ms each): "
                          "the log is too broken to filter")
    return segments, report
