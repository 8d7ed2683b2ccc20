"""One closed-loop run end to end: loop, summary, log, tables, figures into runs/NAME/.

Shared by ``sil``, ``pil`` and ``hil``: they differ only in the controller object.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import click
import numpy as np

from . import exports, report
from .loop import Log, run
from .metrics import summarise
from .output import save_json, signals_deferred, write_run
from .package import Package
from .scenario import Scenario
from .task import is_pose, pose_error


def truth(pkg: Package) -> dict:
    return {"a_d": [float(v) for v in pkg.plant.A_D], "a_k": [float(v) for v in pkg.plant.A_K],
            "a_d_names": pkg.a_d_names, "a_k_names": pkg.a_k_names}


def closed_loop(pkg: Package, scenario: Scenario, controller, plant, duration: float,
                label: str, quiet: bool = False, measurement_hook=None,
                c_loop: bool = False) -> tuple[Log, float]:
    """Run with a progress bar on stderr; returns the log and the wall time.
    ``c_loop``: the whole loop in C (cloop.run_c: same numbers, no Python per period)."""
    steps = int(round(duration / scenario.ts))
    if c_loop:  # built before the clock starts: the real-time factor is the loop's
        from .cloop import load, run_c

        lib = load(pkg, controller.precision)

    def go(progress):
        if c_loop:
            return run_c(pkg, scenario, controller, duration, progress=progress, lib=lib)
        return run(pkg, scenario, controller, plant, duration, progress=progress,
                   measurement_hook=measurement_hook)

    t0 = time.perf_counter()
    if quiet:
        log = go(None)
    else:
        with click.progressbar(length=steps, label=f"  {label}", file=sys.stderr,
                               show_eta=False) as bar:
            log = go(bar.update)
            bar.update(steps - bar.pos)
    return log, time.perf_counter() - t0


def finish(pkg: Package, scenario: Scenario, log: Log, wall: float, controller: str,
           mode: str, precision: str, out: Path, force: bool, extra: dict,
           duration: float | None = None) -> dict:
    """Summarise and write the run folder atomically (signals wait until it is written);
    returns the summary. A run that diverged or was interrupted is written as well."""
    summary = summarise(pkg, scenario, log, controller, mode, precision, duration=duration,
                        extra={
        "wall_time": wall, "real_time_factor": (log.steps * scenario.ts) / wall if wall else None,
        "truth": truth(pkg),
        "plant_payload_kg": (float(pkg.manifest["payload"]["mass"]) + scenario.plant.payload_delta
                             if pkg.manifest.get("payload") else None), **extra})

    def fill(tmp: Path) -> None:
        arrays = log.arrays()
        if is_pose(pkg.manifest["task"]):  # pose: log(R R_d^T), not x - x_d
            arrays["dx"] = pose_error(pkg.plant, arrays["x"], arrays["x_d"])
        np.savez_compressed(tmp / "log.npz", **arrays)
        summary["files"] = ["log.npz", "per_second.csv"] + exports.write_mat(tmp, arrays,
                                                                            summary)
        exports.write_per_second_csv(tmp / "per_second.csv", summary)
        summary["figures"] = report.figures([(summary, arrays)], tmp)
        save_json(tmp / "summary.json", summary)
        (tmp / "tables.md").write_text(report.tables([summary]))

    with signals_deferred() as came:
        write_run(out, force, fill)
    if came and not log.interrupted:  # a signal while writing: the run is complete, say so
        log.interrupted = "interrupted while writing (the run folder is complete)"
        log.exit_code = 130 if came[0] == signal.SIGINT else 143
    return summary


def one_line(s: dict) -> str:
    div = s["diverged"]
    stop = s.get("interrupted") or {}
    if div["diverged"]:
        state = f"DIVERGED at t = {div['time']:.3f} s ({div['reason']})"
    elif s.get("final_position_error") is None:
        state = "no step simulated"
    else:
        mean = s.get("mean_position_error")
        mean_text = (f"mean {mean * 1e3:.4f} mm (per-second samples)" if mean is not None
                     else f"mean {s['mean_position_error_every_step'] * 1e3:.4f} mm (every "
                          "step; shorter than 1 s)")
        state = f"final position error {s['final_position_error'] * 1e3:.4f} mm, {mean_text}"
        if s.get("final_orientation_error") is not None:
            state += f", orientation {s['final_orientation_error'] * 1e3:.3f} mrad"
    if stop.get("interrupted"):
        state = f"INTERRUPTED after {s.get('simulated', 0):.3f} s ({stop['reason']}); " + state
    faults = ", ".join(f"{k} x{v['steps']}" for k, v in s["faults"].items()) or "no faults"
    rtf = s.get("real_time_factor")
    speed = f", {rtf:.0f}x real time" if rtf else ""
    return f"{s['controller'].upper()} {s['scenario']} ({s['mode']}, {s['precision']}): " \
           f"{state}; {faults}{speed}"
