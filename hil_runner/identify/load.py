"""identify's samples from its sources: each read as it is (records.py), the cutoff
chosen from the data unless given (cutoff.py), then filtered and decimated (data.py)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError
from .cutoff import Choice, choose, scoring_cutoff
from .data import filtered
from .records import read_sources
from .samples import Samples


def load_samples(sources: list[Path], pkg: Package, cutoff: float | None = None,
                 decimate: int | None = None, reference: bool = False,
                 topic: str | None = None,
                 columns: dict[str, tuple[str, float]] | None = None,
                 progress: Callable[[float, np.ndarray], None] | None = None,
                 held: bool = False) -> Samples:
    """The samples of every source, filtered at ``cutoff`` Hz (None: cutoff.choose's),
    decimated by ``decimate`` (None: fs / (2 cutoff)). ``topic``: a bag's JointState
    topic; ``columns``: a CSV's names (sources.column_map); ``progress``: called with
    each candidate cutoff and its held-out error per joint while choosing; ``held``: a
    file's torque is a command held over each period (records.read_source)."""
    if decimate is not None and decimate < 1:
        raise RunnerError("--decimate must be at least 1")
    try:
        import scipy.signal  # noqa: F401
    except ImportError:
        raise RunnerError("identify filters with SciPy: pip install scipy") from None
    records = read_sources(sources, pkg, reference, topic, columns, held)
    choice = Choice(float(cutoff), "given (--cutoff)") if cutoff is not None \
        else choose(pkg, records, decimate, progress)
    s = filtered(records, pkg, choice.cutoff, decimate, reference)
    s.choice = choice
    s.logs = [r.report for r in records]
    return s


def validation_samples(sources: list[Path], pkg: Package, topic: str | None = None,
                       columns: dict[str, tuple[str, float]] | None = None,
                       held: bool = False) -> Samples:
    """--validate's data, every sample kept, through the scoring filter
    (cutoff.scoring_cutoff) whatever cutoff the fit used, so that fits at different
    cutoffs are compared on the same torque."""
    records = read_sources(sources, pkg, False, topic, columns, held)
    fc = scoring_cutoff(records)
    s = filtered(records, pkg, fc, 1)
    s.choice = Choice(fc, "the scoring filter: twice the motion's band")
    s.logs = [r.report for r in records]
    return s
