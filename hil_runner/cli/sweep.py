"""``hil-run sweep``: many SIL runs of one scenario with its values varied."""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import click

from contract.manifest import KINDS

from ..loop import Interrupted
from ..package import RunnerError
from .common import (
    EXIT_CODES,
    EXIT_DIVERGED,
    SECONDS,
    Number,
    gather,
    guard,
    plant_option,
    precision_option,
    quiet_option,
    robot_option,
    scenario_option,
    setup,
)


def _controllers(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in names if t not in KINDS]
    if not names or bad:
        raise RunnerError(f"--controller {text!r}: name one or more of {', '.join(KINDS)}, "
                          "separated by commas (e.g. rv,rvs)")
    return list(dict.fromkeys(names))


def _execute(jobs: list, workers: int, scheduler: str | None, quiet: bool
             ) -> tuple[list[dict], str, int, float]:
    """Every job's row (in completion order), why the sweep stopped early and its exit
    code, and the wall time: an interruption or a lost worker keeps what finished."""
    from ..sweep import execute as ex

    rows: list[dict] = []
    interrupted, code = "", 0
    bar = contextlib.nullcontext() if quiet else click.progressbar(
        length=len(jobs), label="  sweep", file=sys.stderr, show_eta=True)

    def on_row(row: dict) -> None:
        rows.append(row)
        if not quiet:
            bar.update(1)

    t0 = time.perf_counter()
    try:
        with bar:
            ex.execute(jobs, workers, scheduler, on_row)
    except KeyboardInterrupt:
        interrupted, code = "interrupted by SIGINT (Ctrl-C)", 130
    except Interrupted as exc:
        interrupted, code = exc.reason, exc.exit_code
    except RunnerError:
        raise
    except Exception as exc:  # a worker died or the cluster went away: keep what finished
        interrupted, code = stopped_by(exc), 1
    return rows, interrupted, code, time.perf_counter() - t0


def stopped_by(exc: Exception) -> str:
    """Why the sweep stopped early, for sweep.json and the console: what went wrong and,
    for a dead local worker, the usual causes."""
    from concurrent.futures.process import BrokenProcessPool

    why = f"stopped by {type(exc).__name__}: {exc}"
    if isinstance(exc, BrokenProcessPool):
        why += (" (a worker process died: out of memory, killed, or a Python script that "
                "starts the sweep without `if __name__ == '__main__':`, which each "
                "worker then runs again; --workers 1 runs in this process)")
    return why


def _write(out: Path, force: bool, rows: list[dict], parsed: list, names: list[str],
           meta: dict, kept: Path | None = None, figures: bool = True) -> None:
    from ..report.output import drawn, save_json, signals_deferred, write_run
    from ..sweep import report

    def fill(tmp: Path) -> None:
        if kept is not None and kept.is_dir():  # the runs' own folders (--keep-runs)
            for half in kept.glob(".*"):  # a run cut while its folder was being written
                shutil.rmtree(half, ignore_errors=True)
            os.replace(kept, tmp / "runs")
        # the data first, then the figures, which may fail without losing it
        meta["files"] = report.write_table(tmp, rows, meta["columns"])
        meta["figures"] = []
        save_json(tmp / "sweep.json", meta)
        (tmp / "tables.md").write_text(report.tables(meta))
        if figures:
            meta["figures"] = drawn(tmp, lambda: report.figures(
                rows, parsed, names, tmp, meta.get("tolerance")), meta)
            save_json(tmp / "sweep.json", meta)

    with signals_deferred():
        write_run(out, force, fill, kind="sweep")


@dataclass
class SweepArgs:
    """sweep's options."""

    robot: Path
    controllers: str
    scenario: str
    varies: tuple[str, ...]
    mode: str
    samples: int
    points: int
    seed: int
    duration: float | None
    tolerance: float
    orientation_tolerance: float
    precision: str
    workers: int | None
    scheduler: str | None
    out: Path | None
    force: bool
    keep_runs: bool
    quiet: bool
    fail_on_diverge: bool
    figures: str
    plant_kind: str


sweep_options = functools.partial(
    gather, SweepArgs, "a",
    robot_option,
    click.option("--controller", "controllers", default="rv,rvs", show_default=True,
                 metavar="NAMES", help="Controllers to run on every sample, comma-separated "
                 "(rv, rvs, baseline); each sees the same values."),
    scenario_option("The sweep varies its values."),
    click.option("--vary", "varies", multiple=True, metavar="KEY=RANGE",
                 help="A value to vary (repeatable): KEY=LO:HI (uniform; a grid of --points), "
                      "KEY=LO:HI:log (log-uniform), KEY=V1,V2,... (these values). KEY: "
                      "payload, a_d_scale, a_k_scale, noise_q, noise_q_dot, noise_x, "
                      "noise_x_dot, alpha, beta, K_scale, Gamma_k_scale, Gamma_d_scale, "
                      "W_scale (docs/sweeps.md)."),
    click.option("--mode", type=click.Choice(["mc", "grid"]), default="mc", show_default=True,
                 help="mc: --samples random draws; grid: every combination."),
    click.option("--samples", type=click.IntRange(1, 1_000_000), default=100,
                 show_default=True, help="Monte Carlo samples (mc mode)."),
    click.option("--points", type=click.IntRange(1, 1000), default=5, show_default=True,
                 help="Grid values per LO:HI range (grid mode)."),
    click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=0, show_default=True,
                 help="Seed of the draws and of each run's sensor noise: the same seed gives "
                      "the same table."),
    click.option("--duration", type=SECONDS, default=None,
                 help="Seconds per run (default: the scenario's)."),
    click.option("--tolerance", type=Number(0.0, 1e6, low_open=True), default=1e-3,
                 show_default=True, help="A run converged: final position error below this "
                 "(m) and no divergence."),
    click.option("--orientation-tolerance", type=Number(0.0, 10.0, low_open=True),
                 default=1e-2, show_default=True, metavar="RAD",
                 help="Pose tasks: a converged run's final orientation error (the angle of "
                      "log(R R_d^T)) is also below this (rad)."),
    precision_option,
    click.option("--workers", type=click.IntRange(1, 1024), default=None,
                 help="Local processes (default: one per core; 1 runs in this process)."),
    click.option("--scheduler", default=None, metavar="ADDRESS",
                 help="Run on a Dask distributed cluster (tcp://host:8786); its workers need "
                      "manipgen installed and the package folder at the same path."),
    click.option("--out", type=click.Path(path_type=Path), default=None,
                 help="Sweep folder (default: runs/sweep-<scenario>)."),
    click.option("--force", is_flag=True, help="Replace an earlier sweep in --out."),
    click.option("--keep-runs", is_flag=True,
                 help="Keep every run's folder (summary.json, log.npz) in OUT/runs/"
                      "SAMPLE-CONTROLLER, which hil-run identify and the other readers of "
                      "run folders take (a Monte Carlo of identification: docs/sweeps.md)."),
    quiet_option,
    click.option("--fail-on-diverge", is_flag=True,
                 help=f"Exit {EXIT_DIVERGED} when any run diverged (for CI gates); the "
                      "sweep's files are written first."),
    click.option("--figures", type=click.Choice(["png", "none"]), default="png",
                 show_default=True, help="none: no figures (the table and sweep.json only). "
                 "A figure that cannot be drawn is a warning: the runs are written first."),
    plant_option,
)


@click.command(epilog=EXIT_CODES)
@sweep_options()
@guard
def sweep(a: SweepArgs):
    """Robustness sweep: many SIL runs with the scenario's values varied, in local
    processes or on a Dask cluster. Writes runs.csv and runs.parquet (one row per run),
    sweep.json, tables.md (convergence rates) and figures (convergence.png, errors.png,
    stability.png). Interrupted, it writes the runs that finished.

    \b
    Examples:
      hil-run sweep --robot generated/planar3 --scenario paper --vary payload=0:0.3 \\
          --samples 50
      hil-run sweep --scenario paper --mode grid --vary alpha=5:40 --points 8 \\
          --controller rv --fail-on-diverge
    """
    from ..sweep import execute as ex
    from ..sweep import plan as pl

    names = _controllers(a.controllers)
    parsed = [pl.parse_vary(v) for v in a.varies]
    if a.scheduler is not None:
        ex.check_scheduler(a.scheduler)
        ex.check_is_scheduler(a.scheduler)  # before any library is built
    s = setup(a.robot, a.scenario, names, "sweep-{name}", a.out, a.force, a.duration,
              kind="sweep")
    pkg, sc, out = s.pkg, s.scenario, s.out
    sc_path = sc.path.resolve()
    pl.check_keys(pkg, parsed, names, a.plant_kind)
    samples_ = pl.plan(parsed, a.mode, a.samples, a.points, a.seed, names)
    build = Path("build").resolve()
    # kept runs are written beside --out while the sweep runs, moved into it at the end
    kept = Path(os.path.abspath(out.parent / f".{out.name}.runs-{os.getpid()}")) \
        if a.keep_runs else None
    jobs = [ex.Job(sample=i, controller=c, values=tuple(v.items()), seed=sd,
                   robot=str(pkg.path.resolve()), scenario=str(sc_path),
                   precision=a.precision, duration=s.duration, tolerance=a.tolerance,
                   build_dir=str(build), keep=str(kept) if kept else "",
                   orientation_tolerance=a.orientation_tolerance, plant=a.plant_kind)
            for i, v, sd in samples_ for c in names]
    try:
        _run_and_write(a, s, names, parsed, samples_, jobs, kept)
    finally:
        if kept is not None:
            shutil.rmtree(kept, ignore_errors=True)


def _run_and_write(a: SweepArgs, s, names: list[str], parsed: list, samples_: list,
                   jobs: list, kept: Path | None) -> None:
    """Run the jobs, write the sweep's folder, say what came of it and exit."""
    from ..sweep import execute as ex
    from ..sweep import plan as pl
    from ..sweep import report

    pkg, sc, out = s.pkg, s.scenario, s.out
    if kept is not None:
        kept.mkdir(parents=True, exist_ok=True)
    ex.prepare(jobs[0])  # build the libraries once here, not once per worker at once
    cores = ex.default_workers()
    workers = a.workers or cores
    if workers > cores and not a.scheduler:
        click.echo(f"hil-run: --workers {workers} on {cores} core(s): running {cores} "
                   "processes (more only wait for a core and start more interpreters)",
                   err=True)
        workers = cores
    where = f"Dask at {a.scheduler}" if a.scheduler else f"{workers} process(es)"
    click.echo(f"hil-run: {len(jobs)} runs ({len(samples_)} samples x {len(names)} "
               f"controllers, {s.duration:g} s each) on {where}", err=True)
    rows, interrupted, code, wall = _execute(jobs, workers, a.scheduler, a.quiet)
    rows.sort(key=lambda r: (r["sample"], names.index(r["controller"])))
    meta = {"generator": "hil-run", "kind": "sweep", "name": out.name, "robot": pkg.name,
            "package": str(pkg.path), "scenario": sc.name,
            "scenario_file": jobs[0].scenario,
            "controllers": names, "vary": [v.text() for v in parsed], "mode": a.mode,
            "samples": len(samples_), "points": a.points if a.mode == "grid" else None,
            "seed": a.seed, "duration": s.duration, "tolerance": a.tolerance,
            "orientation_tolerance": a.orientation_tolerance,
            "precision": a.precision, "plant": a.plant_kind,
            "planned": len(jobs), "completed": len(rows),
            "interrupted": interrupted, "executor": where, "wall_time": wall,
            "runs_per_second": len(rows) / wall if wall else None,
            "rates": report.rates(rows, names), "columns": pl.columns([v.key for v in parsed]),
            "runs": "runs/SAMPLE-CONTROLLER (summary.json, log.npz)" if kept else None}
    _write(out, a.force, rows, parsed, names, meta, kept, a.figures == "png")
    for c, r in meta["rates"].items():
        rate = "-" if r["convergence_rate"] is None else f"{100 * r['convergence_rate']:.1f} %"
        click.echo(f"{c.upper()}: {r['converged']}/{r['runs']} converged ({rate}), "
                   f"{r['diverged']} diverged, {r['rejected']} rejected")
    done = f"{len(rows)}/{len(jobs)} runs in {wall:.1f} s"
    if interrupted:
        click.echo(f"hil-run: INTERRUPTED ({interrupted}) after {done}", err=True)
    written = [*meta["files"], "sweep.json", "tables.md", *meta["figures"]]
    click.echo(f"hil-run: {done}; wrote {out}/ ({', '.join(written)}"
               f"{', runs/' if kept else ''})", err=True)
    diverged = sum(1 for r in rows if r.get("diverged"))
    if code == 0 and a.fail_on_diverge and diverged:
        click.echo(f"hil-run: {diverged} run(s) diverged (--fail-on-diverge)", err=True)
        code = EXIT_DIVERGED
    sys.exit(code)
