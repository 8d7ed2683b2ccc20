"""Each identification source read as it is: a run folder, a CSV (its own column names
through a mapping), a .mat file, or a ROS bag or MCAP file (bags.py); checked for shape
and finiteness, then made regular (logs.py: the nominal rate, stale samples, gaps)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError
from .bags import from_bag, is_bag
from .logs import LogReport, Segment, regular
from .sources import checked, from_csv, from_mat, from_run, held_mean


@dataclass
class Recorded:
    """One source as read: its segments at one fixed rate, each with columns q, tau and
    where given q_dot and q_ref; which signals it holds ("sensed": a run's sensors,
    "simulated": a run's exact state, "file"), and a run's summary."""

    name: str
    segments: list[Segment]
    read: str
    report: LogReport
    summary: dict | None = None

    @property
    def fs(self) -> float:
        return self.report.rate_hz


def read_source(src: Path, pkg: Package, reference: bool = False, topic: str | None = None,
                columns: dict[str, tuple[str, float]] | None = None,
                held: bool = False) -> Recorded:
    """One source (module docstring). ``topic``: a bag's JointState topic; ``columns``:
    a CSV's column for each of our names, with its scale to SI units (sources.column_map);
    ``held``: a file's torque is a controller's command, held over each period (as a
    run's is, whose folder and log.mat are read so anyway): its held mean is fitted."""
    src = Path(src)
    q_ref = summary = None
    read = "file"
    if is_bag(src):
        t, q, q_dot, tau = from_bag(src, list(pkg.joint_names), topic)
    elif src.is_dir():
        t, q, q_dot, tau, summary, read = from_run(src, pkg)
    elif src.is_file() and src.suffix.lower() == ".mat":
        t, q, q_dot, tau, q_ref, read = from_mat(src, pkg.n, reference)
    elif src.is_file():
        t, q, q_dot, tau, q_ref = from_csv(src, pkg.n, reference, columns)
    else:
        raise RunnerError(f"{src}: no such run folder, CSV, .mat file or bag")
    if held and read == "file":
        tau = held_mean(tau)
    cols = {"q": q, "tau": tau, **({"q_dot": q_dot} if q_dot is not None else {}),
            **({"q_ref": q_ref} if q_ref is not None else {})}
    t = np.asarray(t, float)
    checked(str(src), t, cols)
    # a run's own samples are on its period's grid, and its sensors never miss an update
    segments, report = regular(str(src), t, cols, () if read != "file" else ("tau",))
    if q_dot is None:
        report.velocity = "differentiated from q (the filtered q's gradient)"
    return Recorded(str(src), segments, read, report, summary)


def read_sources(sources: list[Path], pkg: Package, reference: bool = False,
                 topic: str | None = None,
                 columns: dict[str, tuple[str, float]] | None = None,
                 held: bool = False) -> list[Recorded]:
    return [read_source(Path(s), pkg, reference, topic, columns, held) for s in sources]
