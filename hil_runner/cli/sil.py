"""``hil-run sil``: the generated controller as a shared library against the plant."""

from __future__ import annotations

import sys

import click

from .common import (
    EXIT_CODES,
    RunArgs,
    echo_run_warnings,
    exit_code,
    guard,
    plant_option,
    precision_option,
    progress_run,
    run_options,
    setup_run,
)


@click.command(epilog=EXIT_CODES)
@run_options
@precision_option
@plant_option
@click.option("--loop", type=click.Choice(["auto", "c", "python"]), default="auto",
              show_default=True, help="The closed loop in C (no Python per period, the same "
              "numbers) or in Python; auto: C where it covers the run (compiled plant, no "
              "sensor noise or encoder, no turning tool).")
@guard
def sil(run: RunArgs, precision, plant_kind, loop):
    """Software in the loop: the generated controller via ctypes against the plant.

    \b
    Examples:
      hil-run sil --scenario paper --controller rvs
      hil-run sil --robot generated/myarm --scenario mine.yaml --precision float
    """
    from .. import runs
    from ..report.tables import one_line

    s = setup_run(run, "sil")
    builds = runs.Builds()
    ctrl = runs.controller(s.pkg, s.scenario, run.controller, precision, builds)
    kind = runs.choose_loop(s.pkg, s.scenario, ctrl, s.duration, loop, plant_kind)
    steps = int(round(s.duration / s.scenario.ts))
    ran = progress_run(f"SIL {run.controller} {s.scenario.name}", run.quiet, steps,
                       lambda progress: runs.run(s.pkg, s.scenario, ctrl, s.duration, loop=kind,
                                                 plant=plant_kind, builds=builds,
                                                 progress=progress))
    info = runs.RunInfo(run.controller, "sil", precision, s.duration,
                        {**runs.plant_facts(builds, s.pkg, s.scenario, plant_kind),
                         "loop": ran.loop}, run.figures == "png")
    summary = runs.finish(s.pkg, s.scenario, ran, info, s.out, run.force)
    click.echo(one_line(summary))
    echo_run_warnings(summary, s.scenario)
    click.echo(f"hil-run: wrote {s.out}/ ({runs.written(summary)})", err=True)
    sys.exit(exit_code(ran.log, summary, run.fail_on_diverge))
