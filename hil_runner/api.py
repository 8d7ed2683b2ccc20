"""The runner from Python (a notebook, a script): the same SIL run as ``hil-run sil``,
returned as data instead of written to a folder.

    from hil_runner.api import simulate
    run = simulate("generated/planar3", "paper", "rv", duration=5.0)
    run.summary["final_position_error"], run.arrays["x"]

No matplotlib backend is chosen or changed; ``hil_runner.report.figures`` draws on
Figure objects of its own when you want the PNGs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .loop import Log, PythonPlant, run
from .metrics import summarise
from .package import Package, RunnerError, load_package
from .runs import truth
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


def make_plant(pkg: Package, sc: Scenario, plant: str | None = "c",
               build_dir: Path | None = None):
    """The compiled plant step (``c``) or plant.py's (``python``), with the scenario's
    payload change; None for None (a run in the C loop, which steps its own plant)."""
    if plant is None:
        return None
    from .clib import PlantStep

    dm = sc.plant.payload_delta
    return PlantStep(pkg, build_dir, payload_delta=dm) if plant == "c" else \
        PythonPlant(pkg, payload_delta=dm)


def sil_parts(pkg: Package, sc: Scenario, controller: str, precision: str = "double",
              plant: str | None = "c", build_dir: Path | None = None):
    """The compiled controller, initialised from the scenario, and the plant
    (``make_plant``)."""
    from .clib import Controller

    if controller not in sc.configs:
        raise RunnerError(f"{sc.path} has no gains for {controller} (gains.{controller}): "
                          f"add them, or pick one of {', '.join(sc.configs)}")
    ctrl = Controller(pkg, precision, build_dir)
    if ctrl.init(sc.configs[controller]):
        raise RunnerError(f"the controller rejected the config of {sc.path} (a gain, period "
                          "or bound is non-finite or out of range)")
    return ctrl, make_plant(pkg, sc, plant, build_dir)


def simulate(robot: str | Path, scenario: str | Path = "paper", controller: str = "rv", *,
             precision: str = "double", plant: str = "c", duration: float | None = None,
             build_dir: str | Path | None = None) -> SilRun:
    """One SIL run of ``robot`` (a generated package folder) on ``scenario`` (a file, or
    the name of a shipped one); nothing is written but the compiled library."""
    pkg = load_package(robot)
    sc = load_scenario(resolve_scenario(scenario), pkg)
    ctrl, step = sil_parts(pkg, sc, controller, precision, plant,
                           Path(build_dir) if build_dir else None)
    duration = duration or sc.duration
    t0 = time.perf_counter()
    log = run(pkg, sc, ctrl, step, duration)
    wall = time.perf_counter() - t0
    # the summary of the run asked for (its last per-second sample is its last step)
    summary = summarise(pkg, sc, log, controller, "sil", precision, duration=duration,
                        extra={"wall_time": wall, "plant": plant, "truth": truth(pkg)})
    return SilRun(package=pkg, scenario=sc, log=log, summary=summary)
