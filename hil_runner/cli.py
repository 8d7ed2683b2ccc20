"""``hil-run``: closed-loop validation of a generated package (SIL, PIL, HIL).

Exit codes: 0 done (a diverged run is a finding, still 0); 2 bad input (package,
scenario, paths, ports); 1 the run could not be completed (link lost, build failed).
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from .package import RunnerError, load_package

CONTROLLER = click.Choice(["rv", "rvs", "baseline"])


def _fail(exc: Exception, code: int = 2) -> None:
    click.echo(f"hil-run: {exc}", err=True)
    sys.exit(code)


def common_options(fn):
    """Options shared by sil, pil and hil."""
    opts = [
        click.option("--robot", type=click.Path(file_okay=False, path_type=Path),
                     default=Path("generated/planar3"), show_default=True,
                     help="Generated package (made by codegen)."),
        click.option("--controller", type=CONTROLLER, default="rv", show_default=True,
                     help="RV, RVS (CONTROLLERS.md) or the PD + gravity baseline."),
        click.option("--scenario", type=click.Path(dir_okay=False, path_type=Path),
                     default=Path("scenarios/paper.yaml"), show_default=True,
                     help="Scenario file: trajectory, gains, estimates, plant options."),
        click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
                     help="Seconds to run (default: the scenario's)."),
        click.option("--out", type=click.Path(path_type=Path), default=None,
                     help="Run folder (default: runs/<scenario>-<controller>-<mode>)."),
        click.option("--force", is_flag=True, help="Replace an earlier run in --out."),
        click.option("--quiet", "-q", is_flag=True, help="No progress bar."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="manipgen")
def main() -> None:
    """Close the loop between a generated controller and its plant.

    \b
    sil      controller compiled as a shared library (ctypes), plant in C or Python
    compare  side-by-side tables, figures and the paper's claims for several runs

    Reads only generated/<name>/ (manifest.json, C sources, plant.py), never the
    generator's internals. Every run writes runs/<name>/: log.npz, summary.json,
    tables.md and figures (fig4..fig7 *.png).
    """


def _setup(robot: Path, scenario_path: Path, controller: str, mode: str, out: Path | None,
           force: bool):
    from .output import check_target
    from .scenario import load_scenario

    pkg = load_package(robot)
    scenario = load_scenario(scenario_path, pkg)
    if controller not in scenario.configs:
        raise RunnerError(f"{scenario_path} has no gains for {controller} (gains.{controller}):"
                          f" add them, or pick one of {', '.join(scenario.configs)}")
    out = out or Path("runs") / f"{scenario.name}-{controller}-{mode}"
    check_target(out, force)
    return pkg, scenario, out


def _guard(fn):
    """Turn the runner's own errors into a message and exit 2, never a traceback."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except RunnerError as exc:
            _fail(exc, 2)
    return wrapper


@main.command()
@common_options
@click.option("--precision", type=click.Choice(["double", "float"]), default="double",
              show_default=True, help="Controller build: double (host) or float (C2000's).")
@click.option("--plant", "plant_kind", type=click.Choice(["c", "python"]), default="c",
              show_default=True, help="Compiled RK4 plant step (fast) or plant.py (readable).")
@_guard
def sil(robot, controller, scenario, duration, out, force, quiet, precision, plant_kind):
    """Software in the loop: the generated controller via ctypes against the plant."""
    from .clib import Controller, PlantStep
    from .loop import PythonPlant
    from .runs import closed_loop, finish, one_line

    pkg, sc, out = _setup(robot, scenario, controller, "sil", out, force)
    ctrl = Controller(pkg, precision)
    if ctrl.init(sc.configs[controller]):
        raise RunnerError(f"the controller rejected the config of {scenario} (a gain, period "
                          "or bound is non-finite or out of range)")
    plant = PlantStep(pkg) if plant_kind == "c" else PythonPlant(pkg.plant)
    duration = duration or sc.duration
    log, wall = closed_loop(pkg, sc, ctrl, plant, duration, f"SIL {controller} {sc.name}",
                            quiet)
    summary = finish(pkg, sc, log, wall, controller, "sil", precision, out, force,
                     {"plant": plant_kind})
    click.echo(one_line(summary))
    click.echo(f"hil-run: wrote {out}/ (summary.json, log.npz, tables.md, figures)", err=True)


@main.command()
@click.argument("runs", nargs=-1, required=True,
                type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--out", type=click.Path(path_type=Path), required=True,
              help="Folder for the comparison (tables.md, figures, claims.md).")
@click.option("--force", is_flag=True, help="Replace an earlier comparison in --out.")
@_guard
def compare(runs, out, force):
    """Side-by-side tables and figures of RUNS (run folders), and the paper's claims."""
    from . import claims, report
    from .output import load_run, save_json, write_run

    loaded = [load_run(r) for r in runs]
    checked = claims.check(loaded)

    def fill(tmp: Path) -> None:
        figures = report.figures(loaded, tmp)
        (tmp / "tables.md").write_text(report.tables([s for s, _ in loaded]))
        text = claims.as_text(checked)
        (tmp / "claims.md").write_text("# The paper's claims against our runs\n\n" + text + "\n")
        save_json(tmp / "compare.json", {"generator": "hil-run", "runs": [str(r) for r in runs],
                                         "claims": checked, "figures": figures})

    write_run(out, force, fill)
    for s, _ in loaded:
        from .runs import one_line
        click.echo(one_line(s))
    if checked:
        click.echo("The paper's claims:")
        click.echo(claims.as_text(checked))
    click.echo(f"hil-run: wrote {out}/ (tables.md, claims.md, compare.json, figures)", err=True)


if __name__ == "__main__":  # pragma: no cover
    main()
