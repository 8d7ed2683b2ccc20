"""The runner from Python (a notebook, a script): the same SIL run as ``hil-run sil``,
returned as data instead of written to a folder.

    from hil_runner.api import simulate
    run = simulate("generated/planar3", "paper", "rv", duration=5.0)
    run.summary["final_position_error"], run.arrays["x"]

No matplotlib backend is chosen or changed; ``hil_runner.report.figures.figures`` draws on
Figure objects of its own when you want the PNGs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .loop.record import Log
from .package import Package, load_package
from .report.metrics import summarise
from .runs import Builds, run, truth
from .runs import controller as make_controller
from .scenario import Scenario, load_scenario, resolve_scenario


@dataclass
class SilRun:
    package: Package
    scenario: Scenario
    log: Log
    summary: dict

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """t, q, q_dot, x, x_dot, x_d, tau, flags, a_d_hat, a_k_hat, s: one row per step."""
        return self.log.arrays()


def simulate(robot: str | Path, scenario: str | Path = "paper", controller: str = "rv", *,
             precision: str = "double", plant: str = "c", loop: str = "auto",
             duration: float | None = None, build_dir: str | Path | None = None) -> SilRun:
    """One SIL run of ``robot`` (a generated package folder) on ``scenario`` (a file, or
    the name of a shipped one), the same run as ``hil-run sil`` (``hil_runner.runs.run``:
    the C loop where it covers the run); nothing is written but the compiled libraries."""
    pkg = load_package(robot)
    sc = load_scenario(resolve_scenario(scenario), pkg)
    builds = Builds(Path(build_dir) if build_dir else None)
    ctrl = make_controller(pkg, sc, controller, precision, builds)
    duration = duration or sc.duration
    ran = run(pkg, sc, ctrl, duration, loop=loop, plant=plant, builds=builds)
    # the summary of the run asked for (its last per-second sample is its last step)
    summary = summarise(pkg, sc, ran.log, controller, "sil", precision, duration=duration,
                        extra={"wall_time": ran.wall, "plant": plant, "loop": ran.loop,
                               "truth": truth(pkg)})
    return SilRun(package=pkg, scenario=sc, log=ran.log, summary=summary)
