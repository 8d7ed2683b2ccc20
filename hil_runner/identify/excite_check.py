"""The closed-loop check of a designed excitation: the written scenario run in SIL with
the base's controller, its amplitudes shrunk until the controller tracks it within the
joints' speed limits (excite.py designs, excite_scenario.py writes)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..package import Package, RunnerError
from ..scenario import Scenario
from .excite import SHRINK, TRIES, Design, rated, speed_limits
from .excite_scenario import scenario_text

CHECK_PERIODS = 3  # periods of the written scenario the closed-loop check runs at most


@dataclass
class Tracked:
    """How a controller followed a written excitation in SIL."""

    controller: str
    diverged: bool
    reason: str
    mean_error: float  # m, of the position rows over the run
    saturated: int  # steps the torque limits clipped
    top_speed: np.ndarray  # per joint, the largest |q_dot| over the run
    seconds: float = math.nan  # how long the checked run was
    note: str = ""  # joints whose speed was not checked, and why

    def too_fast(self, limits: np.ndarray, names: list[str],
                 unheld: dict[str, float] | None = None) -> str:
        """Which joints outran their velocity limit, said; '' if none did. The joints of
        ``unheld`` (the package's plant_step.coulomb_unresolved) are left out: their
        speed in the generated plant is its explicit step's, not the motion's."""
        over = [f"{names[i]} {self.top_speed[i]:.3g} (limit {limits[i]:.3g})"
                for i in np.flatnonzero(self.top_speed > limits)
                if names[i] not in (unheld or {})]
        return ("joint speeds over their limits: " + ", ".join(over)) if over else ""

    def unchecked(self, limits: np.ndarray, names: list[str],
                  unheld: dict[str, float]) -> str:
        """The joints of ``unheld`` over their limit, and why they were not held to it;
        '' if none."""
        over = [f"{names[i]} {self.top_speed[i]:.3g} (limit {limits[i]:.3g}; one plant "
                f"step's Coulomb change of speed {unheld[names[i]]:.3g})"
                for i in np.flatnonzero(self.top_speed > limits) if names[i] in unheld]
        return ("not held to their speed limits, the generated plant cannot hold them at "
                "rest (codegen's warning): " + ", ".join(over)) if over else ""


def track(pkg: Package, path, controller: str, duration: float | None = None) -> Tracked:
    """Run the scenario at ``path`` with ``controller`` in SIL (double); its figures are
    the loop's own statistics over every step."""
    from ..runs import controller as make
    from ..runs import run
    from ..scenario import load_scenario

    sc = load_scenario(path, pkg)
    log = run(pkg, sc, make(pkg, sc, controller), duration).log
    mean = log.stats.get("mean_position_error")
    return Tracked(controller, log.diverged, log.diverged_reason,
                   math.nan if mean is None else float(mean),
                   int(log.stats.get("faults", {}).get("saturated", {}).get("steps", 0)),
                   np.max(np.abs(log.q_dot), axis=0),
                   float(log.t[-1]) if len(log.t) else 0.0)


def tracked_design(pkg: Package, base: Scenario, d: Design, name: str, periods: int,
                   controller: str, scratch, on_diverged=None, hold: bool = False
                   ) -> tuple[Design, str, Tracked, str | None]:
    """The design, its scenario text, how ``controller`` tracked it in SIL, and None,
    or what went wrong: what is written is what the loader accepts and the controller
    follows, both checked on the file ``scratch`` (removed after); where it diverges or
    a joint outruns its velocity limit, the amplitudes are shrunk by SHRINK, up to
    TRIES times (``on_diverged(why)`` told each time). Where it never tracks, the last
    try comes back with the reason, for the caller to write all the same (a design
    that took minutes is not thrown away)."""
    from pathlib import Path

    scratch = Path(scratch)
    limits, names = speed_limits(pkg), pkg.joint_names
    unheld = pkg.manifest["plant_step"].get("coulomb_unresolved") or {}
    try:
        for _ in range(TRIES):
            text = scenario_text(base, d, name, periods, hold)
            try:
                scratch.write_text(text, encoding="utf-8")
            except OSError as exc:
                raise RunnerError(f"{scratch}: cannot write the scenario to check ({exc})"
                                  ) from None
            # the first CHECK_PERIODS periods: --periods 1000 made it a 6-minute run
            tracked = track(pkg, scratch, controller,
                            min(periods, CHECK_PERIODS) * d.trajectory.period)
            why = tracked.reason if tracked.diverged else tracked.too_fast(limits, names,
                                                                           unheld)
            tracked.note = tracked.unchecked(limits, names, unheld)
            if not why:
                return d, text, tracked, None
            last = (d, text, tracked)
            if on_diverged:
                on_diverged(why)
            d = rated(pkg, d, base.ts, SHRINK)
    finally:
        scratch.unlink(missing_ok=True)
    hint = "" if hold else ", hold the estimates (--hold-estimates)"
    return (*last, f"{controller.upper()} with {base.name}'s gains did not track the "
                   f"excitation even at {last[0].shrunk:.2g} of its amplitudes ({why}): "
                   f"lower --share, lengthen --period{hint}, or tune the gains")
