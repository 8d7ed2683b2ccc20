"""The low-pass cutoff chosen from the data by what the fit is for: predicting torque on
data it did not see. Each candidate cutoff (a geometric grid from twice the motion's
bandwidth to CUTOFF_SHARE of the sampling rate) filters the data, and a WLS fit on all
but one of BLOCKS consecutive stretches of it predicts the one left out (blocked
cross-validation: the samples' noise and the model's misfit are correlated in time, so
left-out samples must be far from fitted ones). Each joint's held-out error (RMS, of
its RMS torque) is compared with the smallest that joint reaches at any candidate; the
cutoff chosen is the one whose worst joint is nearest its own best.

Why not a rule of the motion's bandwidth alone: on a real arm's log, the band holding
99.9 % of q's power includes the sensors' noise, and ten times it reached the 100 Hz
cap, six to nine times worse in held-out error than 10 Hz on the big joints.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..package import Package, RunnerError
from .choices import CUTOFF_SHARE
from .data import filtered
from .filters import default_cutoff
from .records import Recorded
from .samples import Samples
from .solve import regressor, weighted_fit

CANDIDATES = 9  # cutoffs tried, geometric between LOW_FACTOR x bandwidth and the cap
LOW_FACTOR = 2.0  # the lowest candidate, of the band that holds 99 % of q's power
BLOCKS = 10  # consecutive stretches, each left out once
EXACT = 1e-6  # held-out error below this everywhere: noise-free data, any cutoff fits


@dataclass
class Choice:
    """The cutoff chosen, why, and every candidate's held-out error per joint."""

    cutoff: float
    why: str
    table: list[tuple[float, np.ndarray]] = field(default_factory=list)

    def yaml(self, joints: list[str], indent: str = "  ") -> list[str]:
        out = [f"{indent}chosen_hz: {self.cutoff:.6g}", f"{indent}why: {json.dumps(self.why)}"]
        if self.table:
            out.append(f"{indent}held_out_error:   # blocked cross-validation, of each "
                       "joint's RMS torque: " + ", ".join(joints))
            out += [f"{indent}  {fc:.4g}: [" + ", ".join(f"{e:.4g}" for e in err) + "]"
                    for fc, err in self.table]
        return out


def scoring_cutoff(records: list[Recorded]) -> float:
    """The filter every fit is scored through, on held-out blocks and on --validate's
    data alike: the lowest candidate, LOW_FACTOR times the motion's band, where the
    motion is whole and the least of the torque sensor's noise is left. One filter for
    all: a fit at 10 Hz scored on torque filtered at 10 Hz and one at 100 Hz on torque
    at 100 Hz are not compared on the same thing (the second carries ten times the
    noise power whatever its parameters)."""
    return float(candidates(records)[0])


def candidates(records: list[Recorded]) -> np.ndarray:
    fs = min(r.fs for r in records)
    lo = LOW_FACTOR * max(r.report.band_hz for r in records)
    hi = CUTOFF_SHARE * fs
    if lo >= hi:
        return np.array([hi])
    return np.geomspace(lo, hi, CANDIDATES)


def clock(s: Samples, records: list[Recorded]) -> np.ndarray:
    """Each kept sample's time on one clock over every source, one after another (two
    runs that both start at 0 s must not share blocks)."""
    out, row, offset, k = np.empty(s.count), 0, 0.0, 0
    for rec in records:
        for _seg in rec.segments:
            count = s.correlation[k][0]
            out[row:row + count] = s.t[row:row + count] + offset
            row, k = row + count, k + 1
        offset += rec.segments[-1].t[-1] - rec.segments[0].t[0] + 1.0
        offset -= rec.segments[0].t[0]
    return out


@dataclass
class Target:
    """What every candidate's fit is scored on: the data through one filter (the
    lowest candidate's, whose torque noise is the least), on the common clock."""

    H: np.ndarray  # (count, n, p)
    tau: np.ndarray  # (count, n)
    at: np.ndarray  # clock
    guard: float  # s kept apart between fitted and scored samples (the filter's reach)


def target(pkg: Package, records: list[Recorded], fc: float) -> Target:
    s = filtered(records, pkg, fc)
    return Target(regressor(pkg, s).reshape(s.count, pkg.n, -1), s.tau, clock(s, records),
                  1.0 / fc)


def held_out_error(pkg: Package, records: list[Recorded], fc: float,
                   decimate: int | None, goal: Target) -> np.ndarray:
    """Each joint's torque error, of its RMS torque, on blocks of ``goal`` left out of
    a fit at cutoff fc: the fit sees none of the samples within goal.guard of a block
    (the filters spread each sample over about that)."""
    s = filtered(records, pkg, fc, decimate)
    n = pkg.n
    H = regressor(pkg, s).reshape(s.count, n, -1)
    at = clock(s, records)
    edges = np.linspace(goal.at[0], goal.at[-1], BLOCKS + 1)
    edges[-1] = np.nextafter(edges[-1], np.inf)
    pred = np.full_like(goal.tau, np.nan)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        train = (at < lo - goal.guard) | (at >= hi + goal.guard)
        test = (goal.at >= lo) & (goal.at < hi)
        if not test.any():
            continue
        Ht = H[train].reshape(-1, H.shape[-1])
        tt = s.tau[train].reshape(-1)
        if len(tt) < Ht.shape[1]:
            raise RunnerError("too few samples to fit with a block left out")
        a, *_ = np.linalg.lstsq(Ht, tt, rcond=None)
        a, *_ = weighted_fit(Ht, tt, (tt - Ht @ a).reshape(-1, n), n)
        pred[test] = (goal.H[test] @ a).reshape(-1, n)
    scored = np.all(np.isfinite(pred), axis=1)
    tau = goal.tau[scored]
    size = np.sqrt(np.mean(tau ** 2, axis=0))
    return np.sqrt(np.mean((pred[scored] - tau) ** 2, axis=0)) / np.where(size > 0, size,
                                                                          1.0)


def _worst(errors: np.ndarray) -> np.ndarray:
    """Per candidate, its worst joint's error over that joint's best."""
    return (errors / np.maximum(errors.min(axis=0), 1e-300)).max(axis=1)


def _best(table: list[tuple[float, np.ndarray]]) -> int:
    return int(np.argmin(_worst(np.array([e for _, e in table]))))


def choose(pkg: Package, records: list[Recorded], decimate: int | None = None,
           progress: Callable[[float, np.ndarray], None] | None = None) -> Choice:
    """The cutoff for these records (module docstring). Runs without sensor models
    (the plant's exact state) have no noise to filter: the bandwidth rule's cutoff."""
    if all(r.read == "simulated" for r in records):
        fc = min(default_cutoff(seg.cols["q"], r.fs) for r in records for seg in r.segments)
        return Choice(fc, "exact simulated states: the motion's bandwidth rule")
    table: list[tuple[float, np.ndarray]] = []

    def trial(fc: float) -> None:
        try:
            with np.errstate(all="ignore"):
                err = held_out_error(pkg, records, fc, decimate, goal)
        except (RunnerError, np.linalg.LinAlgError):
            return  # too few samples kept at this cutoff
        if np.all(np.isfinite(err)):
            table.append((fc, err))
            if progress:
                progress(fc, err)

    grid = candidates(records)
    goal = target(pkg, records, scoring_cutoff(records))
    for fc in grid:
        trial(float(fc))
    if table and len(grid) > 1:
        # one refinement: the geometric midpoints beside the best so far
        k = _best(table)
        ratio = math.sqrt(grid[1] / grid[0])
        for fc in (table[k][0] / ratio, table[k][0] * ratio):
            if grid[0] <= fc <= grid[-1]:
                trial(float(fc))
        table.sort(key=lambda row: row[0])
    if not table:
        raise RunnerError("no cutoff between twice the motion's bandwidth and "
                          f"{CUTOFF_SHARE:g} of the sampling rate leaves enough samples to "
                          "fit: give --cutoff, or a longer log")
    errors = np.array([e for _, e in table])
    if errors.max() < EXACT:
        fc = min(default_cutoff(seg.cols["q"], r.fs) for r in records for seg in r.segments)
        return Choice(fc, f"the data fits at every cutoff to {EXACT:g} (noise-free): the "
                          "motion's bandwidth rule", table)
    k = _best(table)
    worst = _worst(errors)
    return Choice(table[k][0], f"blocked cross-validation ({BLOCKS} blocks): every joint's "
                  f"held-out error within {worst[k]:.3g}x of its best over "
                  f"{len(table)} cutoffs", table)
