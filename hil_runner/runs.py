"""One closed-loop run, whoever asks for it: ``run`` decides the loop (C or Python),
builds what it needs once and steps it; ``finish`` writes the run folder.

``hil-run sil``, ``pil`` and ``hil``, ``api.simulate`` and every sweep worker call
``run``, so a run is the same run whichever way it was asked for: the C loop wherever it
covers the run (a compiled controller and plant, no sensor noise or encoder, no turning
tool; the same numbers as the Python loop bit for bit), the Python loop otherwise (and
for a controller behind a link).
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from contract.task import is_pose

from .bind import Controller, PlantStep
from .loop import cloop, pyloop
from .loop.record import Log
from .package import Package, RunnerError
from .report import exports, figures, tables
from .report.metrics import summarise
from .report.output import drawn, save_json, signals_deferred, write_run
from .scenario import Scenario
from .scenario.definitions import PYTHON_HOLDS
from .task_error import pose_error

LOOPS = ("auto", "c", "python")
PLANTS = ("c", "python", "mujoco")


def truth(pkg: Package) -> dict:
    return {"a_d": [float(v) for v in pkg.plant.A_D], "a_k": [float(v) for v in pkg.plant.A_K],
            "a_d_names": pkg.a_d_names, "a_k_names": pkg.a_k_names,
            # what fig7 names its panels with: each base parameter's kind and formula
            "a_d_kinds": [e["kind"] for e in pkg.manifest["a_d"]],
            "a_d_formulas": [e["formula"] for e in pkg.manifest["a_d"]]}


@dataclass
class Builds:
    """The compiled pieces of runs, built on first use and kept: controllers and C loops
    per precision, plant steps per (kind, period). A sweep's worker keeps one for all
    its runs; ``hil-run pil`` fills it before the firmware starts, so nothing compiles
    while the other end waits."""

    build_dir: Path | None = None
    _items: dict = field(default_factory=dict, repr=False)

    def _get(self, key: tuple, make: Callable):
        if key not in self._items:
            self._items[key] = make()
        return self._items[key]

    def controller(self, pkg: Package, precision: str) -> Controller:
        return self._get(("controller", str(pkg.path), precision),
                         lambda: Controller(pkg, precision, self.build_dir))

    def c_loop(self, pkg: Package, precision: str):
        return self._get(("c_loop", str(pkg.path), precision),
                         lambda: cloop.load(pkg, precision, self.build_dir))

    def plant(self, pkg: Package, sc: Scenario, kind: str):
        """The plant step over ``sc.ts`` with the scenario's payload change (set on the
        kept step at every call: runs of one sweep differ in it)."""
        if kind not in PLANTS:
            raise RunnerError(f"plant {kind!r}: choose one of {', '.join(PLANTS)}")
        if kind == "python" and not pkg.has("plant.py"):
            raise RunnerError(f"{pkg.path} has no plant.py: regenerate the package, or "
                              "run the compiled plant (--plant c)")
        unmodeled = sc.plant.unmodeled
        if kind == "mujoco":
            from .loop.mujoco_plant import MujocoPlant  # the optional engine, imported on use

            # a sweep's runs differ in what is unmodeled: one MuJoCo model for each
            key = ("plant", str(pkg.path), kind, sc.ts, repr(unmodeled))
            step = self._get(key, lambda: MujocoPlant(pkg, sc.ts, unmodeled, self.build_dir))
        else:
            engine_only = unmodeled.engine_only(kind)
            if engine_only:
                held = " or --plant python" if set(engine_only) <= set(PYTHON_HOLDS) else ""
                raise RunnerError(
                    f"{sc.path}: plant.unmodeled.{engine_only[0]} is not modelled by the "
                    f"{'compiled' if kind == 'c' else 'numpy'} plant: run with --plant "
                    f"mujoco{held} (pip install 'manipgen[mujoco]'), or remove "
                    f"{', '.join(engine_only)} from plant.unmodeled")
            if kind == "c":
                step = self._get(("plant", str(pkg.path), kind, sc.ts),
                                 lambda: PlantStep(pkg, sc.ts, self.build_dir))
            else:  # plant.py holds the armature, damping, stops and lag: a plant for each
                arm, lag = np.asarray(unmodeled.armature, float), unmodeled.actuator_lag
                damp, stops = np.asarray(unmodeled.damping, float), unmodeled.stops
                step = self._get(("plant", str(pkg.path), kind, sc.ts, repr(arm), lag,
                                  repr(damp), stops),
                                 lambda: pyloop.PythonPlant(pkg, sc.ts, armature=arm,
                                                            lag=lag, damping=damp,
                                                            stops=stops))
                step.applied = np.zeros(pkg.n)  # every run starts with the actuator at rest
        step.payload_delta = sc.plant.payload_delta
        return step


def plant_facts(builds: Builds, pkg: Package, sc: Scenario, kind: str) -> dict:
    """summary.json's account of the plant a run stepped: its kind, the MuJoCo
    engine's version and steps where it was MuJoCo, what plant.unmodeled added."""
    out: dict = {"plant": kind}
    if kind == "mujoco":
        out["mujoco"] = builds.plant(pkg, sc, kind).describe()
    if sc.plant.unmodeled.as_dict():
        out["unmodeled"] = sc.plant.unmodeled.as_dict()
    return out


def controller(pkg: Package, sc: Scenario, kind: str, precision: str = "double",
               builds: Builds | None = None) -> Controller:
    """The compiled controller of ``kind``, initialised from the scenario's config."""
    if kind not in sc.configs:
        raise RunnerError(f"{sc.path} has no gains for {kind} (gains.{kind}): add them, or "
                          f"pick one of {', '.join(sc.configs)}")
    ctrl = (builds or Builds()).controller(pkg, precision)
    if ctrl.init(sc.configs[kind]):
        raise RunnerError(f"the controller rejected the config of {sc.path} (a gain, period "
                          "or bound is non-finite or out of range)")
    return ctrl


def choose_loop(pkg: Package, sc: Scenario, ctrl, duration: float, loop: str = "auto",
                plant: str = "c", measurement_hook: Callable | None = None) -> str:
    """"c" or "python": the C loop where it covers the run and ``loop`` allows it;
    RunnerError for ``loop="c"`` on a run it does not cover."""
    if loop not in LOOPS:
        raise RunnerError(f"loop {loop!r}: choose one of {', '.join(LOOPS)}")
    covered = isinstance(ctrl, Controller) and \
        cloop.covers(pkg, sc, duration, plant, measurement_hook)
    if loop == "c" and not covered:
        raise RunnerError("--loop c runs a compiled controller and plant without sensor "
                          "noise, encoder quantisation or a turning tool (trajectory.spin): "
                          "use --loop python")
    return "c" if covered and loop != "python" else "python"


@dataclass
class RunResult:
    """A run's log, its wall time (the loop's alone: nothing compiled inside it) and the
    loop that ran it."""

    log: Log
    wall: float
    loop: str


def run(pkg: Package, sc: Scenario, ctrl, duration: float | None = None, *,
        loop: str = "auto", plant: str = "c", builds: Builds | None = None,
        progress: Callable[[int], None] | None = None,
        measurement_hook: Callable | None = None) -> RunResult:
    """Run ``ctrl`` (a compiled ``Controller``, or any controller object, e.g. the
    firmware behind a link) on ``sc`` for ``duration`` s (the scenario's by default)."""
    duration = sc.duration if duration is None else duration
    builds = builds or Builds()
    kind = choose_loop(pkg, sc, ctrl, duration, loop, plant, measurement_hook)
    if kind == "c":  # built before the clock starts: the real-time factor is the loop's
        lib = builds.c_loop(pkg, ctrl.precision)
        t0 = time.perf_counter()
        log = cloop.run_c(pkg, sc, ctrl, duration, progress=progress, lib=lib)
    else:
        step = builds.plant(pkg, sc, plant)
        t0 = time.perf_counter()
        log = pyloop.run(pkg, sc, ctrl, step, duration, progress=progress,
                         measurement_hook=measurement_hook)
    return RunResult(log, time.perf_counter() - t0, kind)


@dataclass
class RunInfo:
    """What a run folder says of how the run was made."""

    controller: str
    mode: str  # sil | pil | hil
    precision: str
    duration: float | None = None
    extra: dict = field(default_factory=dict)
    figures: bool = True  # --figures none: a script's or a loop's run, without PNGs


def finish(pkg: Package, sc: Scenario, ran: RunResult, info: RunInfo, out: Path, force: bool
           ) -> dict:
    """Summarise and write the run folder atomically (signals wait until it is written);
    returns the summary. A run that diverged or was interrupted is written as well."""
    log, wall = ran.log, ran.wall
    summary = summarise(pkg, sc, log, info.controller, info.mode, info.precision,
                        duration=info.duration, extra={
        "wall_time": wall, "real_time_factor": (log.steps * sc.ts) / wall if wall else None,
        "truth": truth(pkg),
        "plant_payload_kg": (float(pkg.manifest["payload"]["mass"]) + sc.plant.payload_delta
                             if pkg.manifest.get("payload") else None), **info.extra})

    def fill(tmp: Path) -> None:
        arrays = log.arrays()
        if is_pose(pkg.manifest["task"]):  # pose: log(R R_d^T), not x - x_d
            arrays["dx"] = pose_error(pkg.plant, arrays["x"], arrays["x_d"])
        np.savez_compressed(tmp / "log.npz", **arrays)
        summary["files"] = ["log.npz", "per_second.csv"] + exports.write_mat(
            tmp, arrays, summary, lambda: reference_rates(sc, arrays["t"]))
        exports.write_per_second_csv(tmp / "per_second.csv", summary)
        save_json(tmp / "summary.json", summary)  # before the figures: they may fail
        summary["figures"] = drawn(tmp, lambda: figures.figures([(summary, arrays)], tmp),
                                   summary) if info.figures else []
        save_json(tmp / "summary.json", summary)
        (tmp / "tables.md").write_text(tables.tables([summary]))

    with signals_deferred() as came:
        write_run(out, force, fill)
    if came and not log.interrupted:  # a signal while writing: the run is complete, say so
        log.interrupted = "interrupted while writing (the run folder is complete)"
        log.exit_code = 130 if came[0] == signal.SIGINT else 143
        # and so does its summary, whose exit code is the process's
        summary["interrupted"] = {"interrupted": True, "reason": log.interrupted,
                                  "exit_code": log.exit_code}
        save_json(out / "summary.json", summary)
    return summary


def reference_rates(sc: Scenario, t: np.ndarray) -> dict[str, np.ndarray]:
    """x_dot_d and x_ddot_d at the logged times (the log keeps x_d only)."""
    m = len(sc.trajectory(0.0)[0])
    rates = np.empty((len(t), m)), np.empty((len(t), m))
    for i, ti in enumerate(t):
        _, rates[0][i], rates[1][i] = sc.trajectory(float(ti))
    return {"x_dot_d": rates[0], "x_ddot_d": rates[1]}


def written(summary: dict) -> str:
    """What a run folder holds, for the console: every file, and why log.mat is not
    there when it is not."""
    files = ["summary.json", "tables.md", *summary.get("files", []),
             *summary.get("figures", [])]
    note = f"; log.mat {summary['log_mat']}" if summary.get("log_mat") else ""
    return ", ".join(files) + note
