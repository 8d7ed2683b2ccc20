"""What every ``hil-run`` command shares: the exit codes, the guard that turns the
runner's errors into a message and an exit code (never a traceback), option decorators
declared once, checked number types, and the one helper that resolves a package, a
scenario and an output folder."""

from __future__ import annotations

import functools
import math
import os
import signal
import sys
from dataclasses import dataclass, fields
from pathlib import Path

import click

from contract.laws import LAWS
from contract.manifest import KINDS

from ..loop import Interrupted
from ..package import Package, RunnerError, load_package

CONTROLLER = click.Choice(list(KINDS))
EXIT_DIVERGED = 3
EXIT_OVERRUN = 4
EXIT_CODES = """\b
Exit codes:
  0    done (a diverged run is a finding, still 0 without --fail-on-diverge)
  1    the run could not be completed: link lost, firmware died, build failed
       (what was simulated is written, marked interrupted)
  2    bad input: package, scenario, paths, ports, options
  3    the run diverged and --fail-on-diverge was given
  4    pil, hil: the run is written, but its firmware would not keep real time
       on the part (worst period past Ts); --allow-overrun accepts it
  130  SIGINT (Ctrl-C), 143 SIGTERM: what was simulated is written first"""
# written out (not read from the package data) so that --help answers at once; the CLI
# tests check it names every shipped scenario
SHIPPED = ("paper, paper-literal, scara4-circle, puma560-circle, scara4-auto, ur5-pose (a "
           "UR5 from its URDF, docs/pose.md), planar3-excite (an identification "
           "excitation, hil-run excite)")


class Number(click.ParamType):
    """A finite float in [low, high] (``low_open``: > low): nan, inf and numbers out of
    range are refused with exit 2 before anything runs."""

    name = "number"

    def __init__(self, low: float | None = None, high: float | None = None,
                 low_open: bool = False):
        self.low, self.high, self.low_open = low, high, low_open

    def convert(self, value, param, ctx):
        if isinstance(value, float):
            x = value
        else:
            try:
                x = float(str(value).strip())
            except ValueError:
                self.fail(f"{value!r} is not a number", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r}: give a finite number", param, ctx)
        if self.low is not None and (x < self.low or (self.low_open and x == self.low)):
            self.fail(f"{x:g} must be {'>' if self.low_open else '>='} {self.low:g}", param,
                      ctx)
        if self.high is not None and x > self.high:
            self.fail(f"{x:g} must be <= {self.high:g}", param, ctx)
        return x


SECONDS = Number(0.0, 1e8, low_open=True)


def _on_sigterm(signum, frame):  # noqa: ARG001
    raise Interrupted("terminated by SIGTERM", 143)


def fail(exc: Exception | str, code: int = 2) -> None:
    click.echo(f"hil-run: {exc}", err=True)
    sys.exit(code)


def guard(fn):
    """Turn the runner's own errors into a message and exit 2, never a traceback; a
    SIGTERM ends a run like Ctrl-C does (what was simulated is written, exit 143)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            signal.signal(signal.SIGTERM, _on_sigterm)
        except ValueError:  # not the main thread (tests): leave SIGTERM alone
            pass
        from ..report.output import release_locks

        try:
            return fn(*args, **kwargs)
        except RunnerError as exc:
            fail(exc, exc.exit_code)
        except Interrupted as exc:  # before the loop started: nothing to write
            fail(exc, exc.exit_code)
        except KeyboardInterrupt:
            fail("interrupted by SIGINT (Ctrl-C) before the run started", 130)
        finally:
            release_locks()
    return wrapper


def exit_code(log, summary: dict, fail_on_diverge: bool) -> int:
    if log.interrupted:
        return log.exit_code or 1
    if fail_on_diverge and summary["diverged"]["diverged"]:
        return EXIT_DIVERGED
    return 0


def stack_options(*opts):
    """Click decorators applied as one, in the order given."""
    def apply(fn):
        for opt in reversed(opts):
            fn = opt(fn)
        return fn
    return apply


def robot_option(fn):
    return click.option("--robot", type=click.Path(file_okay=False, path_type=Path),
                        default=None,
                        help="Generated package (made by codegen). Default: "
                             "generated/<robot> under the working folder, for the robot the "
                             "scenario names.")(fn)


def find_robot(scenario_file: Path) -> Path:
    """--robot left out: generated/<robot> of the scenario's ``robot:``, here."""
    from ..scenario.load import scenario_robot

    name = scenario_robot(scenario_file)
    if name is None:
        raise RunnerError(f"{scenario_file} names no robot: pass --robot DIR (a package "
                          "made by codegen)")
    folder = Path("generated") / name
    if (folder / "manifest.json").is_file():
        return folder
    from_example = (f"`codegen example {name} > {name}.yaml && codegen {name}.yaml`"
                    if _is_example(name) else f"`codegen <{name}'s spec or URDF>`")
    raise RunnerError(f"the scenario is for robot {name!r} and there is no {folder}/ here: "
                      f"make it with {from_example} (it writes {folder}/), or pass --robot "
                      "DIR")


def _is_example(name: str) -> bool:
    """Whether codegen ships an example spec of this name (read from the installed
    package data, without importing the generator)."""
    from importlib import resources

    try:
        return resources.files("generator.robots").joinpath(f"{name}.yaml").is_file()
    except ModuleNotFoundError:
        return False


def scenario_option(extra: str = ""):
    return click.option("--scenario", default="paper", show_default=True,
                        help="Scenario file, or the name of a shipped one: " + SHIPPED
                        + "." + (" " + extra if extra else ""))


def controller_option(fn):
    return click.option("--controller", type=CONTROLLER, default="rv", show_default=True,
                        help="; ".join(f"{law.name}: {law.doc}" for law in LAWS)
                        + " (docs/controllers.md).")(fn)


def duration_option(help_: str = "Seconds to run (default: the scenario's)."):
    return click.option("--duration", type=SECONDS, default=None, help=help_)


def precision_option(fn):
    return click.option("--precision", type=click.Choice(["double", "float"]),
                        default="double", show_default=True,
                        help="Controller build: double (host) or float (C2000's).")(fn)


def echo_run_warnings(summary: dict, sc) -> None:
    """What the run found that the scenario's own warnings (said before it) did not."""
    for warning in summary.get("warnings", []):
        if warning not in sc.warnings:
            click.echo(f"hil-run: warning: {warning}", err=True)
    if (summary.get("mujoco") or {}).get("model_edited_since_codegen"):
        click.echo("hil-run: warning: the package's mujoco.xml was edited since codegen wrote "
                   "it: the run used it as edited (summary.json has its sha256)", err=True)


def plant_option(fn):
    return click.option("--plant", "plant_kind", type=click.Choice(["c", "python", "mujoco"]),
                        default="c", show_default=True,
                        help="Compiled plant step (fast), plant.py (readable), or the arm "
                        "in MuJoCo (an engine the derivation did not make; with the "
                        "scenario's plant.unmodeled; pip install 'manipgen[mujoco]').")(fn)


quiet_option = click.option("--quiet", "-q", is_flag=True, help="No progress bar.")


def gather(cls, name: str, *opts):
    """Declare the options ``opts`` and hand them to the command as one ``cls``
    instance, keyword ``name`` (a dataclass whose fields are the options' names): a
    command takes a few grouped arguments, not one per option."""
    def deco(fn):
        keys = [f.name for f in fields(cls)]

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            values = {k: kwargs.pop(k) for k in keys}
            return fn(*args, **{name: cls(**values)}, **kwargs)
        return stack_options(*opts)(wrapper)
    return deco


@dataclass
class RunArgs:
    """The options shared by sil, pil and hil."""

    robot: Path
    controller: str
    scenario: str
    duration: float | None
    out: Path | None
    force: bool
    quiet: bool
    fail_on_diverge: bool
    figures: str


def run_options(fn):
    """Options shared by sil, pil and hil, as ``run: RunArgs``."""
    return gather(
        RunArgs, "run",
        robot_option, controller_option, scenario_option(
            "It gives the trajectory, gains, estimates and plant options."),
        duration_option(),
        click.option("--out", type=click.Path(path_type=Path), default=None,
                     help="Run folder (default: runs/<scenario>-<controller>-<mode>)."),
        click.option("--force", is_flag=True, help="Replace an earlier run in --out."),
        quiet_option,
        click.option("--fail-on-diverge", is_flag=True,
                     help=f"Exit {EXIT_DIVERGED} when the run diverges (for CI gates)."),
        click.option("--figures", type=click.Choice(["png", "none"]), default="png",
                     show_default=True,
                     help="none: no figures (most of a short run's time; for scripts and "
                          "loops). `hil-run compare` draws them later from the folder."),
    )(fn)


def need_gains(sc, kinds: list[str]) -> None:
    """RunnerError naming the laws the scenario has no gains for."""
    missing = [k for k in kinds if k not in sc.configs]
    if missing:
        raise RunnerError(f"{sc.path} has no gains for {', '.join(missing)} (gains."
                          f"{missing[0]}): add them, or pick one of {', '.join(sc.configs)}")


@dataclass
class Setup:
    """A command's resolved inputs: the package, the scenario and the output folder."""

    pkg: Package
    scenario: object
    out: Path | None
    duration: float


def setup(robot: Path | None, scenario: str, kinds: list[str] | None = None,
          default_out: str | None = None, out: Path | None = None, force: bool = False,
          duration: float | None = None, kind: str = "run") -> Setup:
    """The package and scenario of a command (every gain law in ``kinds`` checked), the
    duration (the scenario's unless given; at most its step limit) and, with
    ``default_out`` (a name under runs/, formatted with the scenario's name), the
    output folder, checked to be writable and not an earlier result without --force."""
    from ..report.output import check_target
    from ..scenario import load_scenario, resolve_scenario
    from ..scenario.definitions import MAX_STEPS

    scenario_file = resolve_scenario(scenario)
    pkg = load_package(robot if robot is not None else find_robot(scenario_file))
    sc = load_scenario(scenario_file, pkg)
    for warning in sc.warnings:
        click.echo(f"hil-run: warning: {sc.path}: {warning}", err=True)
    need_gains(sc, kinds or [])
    duration = duration or sc.duration
    if duration / sc.ts > MAX_STEPS:
        raise RunnerError(f"--duration {duration:g} s at ts = {sc.ts:g} s is "
                          f"{duration / sc.ts:.3g} steps (at most {MAX_STEPS:.3g}): shorten "
                          "it or raise the scenario's ts")
    if default_out is not None:
        out = out or Path("runs") / default_out.format(name=sc.name)
        check_target(out, force, kind=kind)
    return Setup(pkg, sc, out, duration)


def setup_run(run: RunArgs, mode: str) -> Setup:
    """``setup`` of a sil, pil or hil run: runs/<scenario>-<controller>-<mode> unless
    --out is given."""
    return setup(run.robot, run.scenario, [run.controller],
                 "{name}-" + f"{run.controller}-{mode}", run.out, run.force, run.duration)


class _Deciles:
    """Progress where stderr is no terminal (a CI log, a pipe): a line at each tenth of
    the steps, where a bar would print nothing until the end."""

    def __init__(self, label: str, steps: int):
        self.label, self.steps, self.pos, self.said = label, max(1, steps), 0, 0

    def update(self, n: int) -> None:
        self.pos += n
        tenth = min(10, self.pos * 10 // self.steps)
        if tenth > self.said and tenth < 10:
            self.said = tenth
            click.echo(f"  {self.label}: {10 * tenth} % ({self.pos} of {self.steps} steps)",
                       err=True)


def progress_run(label: str, quiet: bool, steps: int, go):
    """``go(progress)`` with a progress bar of ``steps`` on stderr (none with quiet; a
    line each tenth where stderr is no terminal)."""
    if quiet:
        return go(None)
    if not sys.stderr.isatty():
        click.echo(f"  {label}", err=True)
        return go(_Deciles(label, steps).update)
    with click.progressbar(length=steps, label=f"  {label}", file=sys.stderr,
                           show_eta=False) as bar:
        result = go(bar.update)
        bar.update(steps - bar.pos)
    return result


def write_text(path: Path, text: str) -> None:
    """One text file, atomically (contract.atomic); a failure is a RunnerError naming it.
    Whether ``path`` may be replaced is the caller's check, made before the work."""
    from contract.atomic import OutputError, write_file

    try:
        write_file(path, text)
    except OutputError as exc:
        raise RunnerError(str(exc)) from None


def refuse_existing(out: Path, force: bool) -> None:
    """--out names a file written before (refused without --force), or a place no file
    can be written: said before any work (excite said so after a 40 s design)."""
    if (out.exists() or out.is_symlink()) and not force:
        raise RunnerError(f"{out} exists; choose another --out or pass --force")
    if out.is_dir():
        raise RunnerError(f"{out} is a folder; --out names a file")
    parent = out.parent
    if not parent.is_dir():
        what = "is a file, not a folder" if parent.exists() else "does not exist"
        raise RunnerError(f"cannot write {out}: {parent} {what}; create the folder or "
                          "choose another --out")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise RunnerError(f"cannot write {out}: {parent} is not writable")
