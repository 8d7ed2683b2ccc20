"""``hil-run sil``: the generated controller as a shared library against the plant."""

from __future__ import annotations

import sys

import click

from .common import (
    EXIT_CODES,
    exit_code,
    guard,
    plant_option,
    precision_option,
    progress_run,
    run_options,
    setup,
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
def sil(robot, controller, scenario, duration, out, force, quiet, fail_on_diverge, precision,
        plant_kind, loop):
    """Software in the loop: the generated controller via ctypes against the plant."""
    from ..report.tables import one_line
    from ..runs import Builds, RunInfo, choose_loop, finish, run
    from ..runs import controller as make_controller

    s = setup(robot, scenario, [controller], "{name}-" + f"{controller}-sil", out, force,
              duration)
    builds = Builds()
    ctrl = make_controller(s.pkg, s.scenario, controller, precision, builds)
    kind = choose_loop(s.pkg, s.scenario, ctrl, s.duration, loop, plant_kind)
    steps = int(round(s.duration / s.scenario.ts))
    ran = progress_run(f"SIL {controller} {s.scenario.name}", quiet, steps, lambda progress: run(
        s.pkg, s.scenario, ctrl, s.duration, loop=kind, plant=plant_kind, builds=builds,
        progress=progress))
    summary = finish(s.pkg, s.scenario, ran, RunInfo(controller, "sil", precision, s.duration,
                                                     {"plant": plant_kind, "loop": ran.loop}),
                     s.out, force)
    click.echo(one_line(summary))
    click.echo(f"hil-run: wrote {s.out}/ (summary.json, log.npz, tables.md, figures)", err=True)
    sys.exit(exit_code(ran.log, summary, fail_on_diverge))
