"""``codegen``: robot spec -> verified C kernels, numpy plant and manifest.

Exit codes: 0 done; 1 ``--check`` found stale files; 2 bad input (spec, paths).
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import click

# the heavy stages (SymPy, CasADi) are imported where they are used, so that --help
# and a bad option answer at once


def _split(text: str | None) -> list[str] | None:
    return None if text is None else [t.strip() for t in text.split(",") if t.strip()]


def _write_spec(path: Path, text: str, what: str = "") -> None:
    """--spec-out: never over a file of the user's; atomically."""
    from contract.atomic import OutputError, write_file

    if path.exists():
        click.echo(f"codegen: {path} exists; choose another --spec-out (nothing is "
                   "overwritten)", err=True)
        sys.exit(2)
    _written(lambda: write_file(path, text), OutputError,
             what or f"{path} (the spec read from the URDF)")


def _written(write, error: type[Exception], what: str) -> None:
    """``write()``; its ``error`` is a message and exit 2, else say what was written."""
    try:
        write()
    except error as exc:
        click.echo(f"codegen: {exc}", err=True)
        sys.exit(2)
    click.echo(f"codegen: wrote {what}", err=True)


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="manipgen", prog_name="codegen")
@click.argument("spec", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output directory (default: generated/<name>/).")
@click.option("--precision", type=click.Choice(["double", "float", "both"]), default="both",
              show_default=True, help="Which C builds to emit: double (host), float (C2000).")
@click.option("--check", is_flag=True,
              help="Regenerate in memory and exit 1 naming every file that differs from --out.")
@click.option("--verbose", "-v", is_flag=True, help="Report each step and its time.")
@click.option("--base", default=None, metavar="LINK",
              help="URDF only: the link the arm is mounted on (default: the root link).")
@click.option("--tip", default=None, metavar="LINK",
              help="URDF only: the link whose origin is the tool point (default: the only "
                   "leaf below --base).")
@click.option("--task", default=None, metavar="COORDS",
              help="URDF only: task coordinates, comma-separated (default: x,y,z; x,y for a "
                   "2-joint arm; x,y,z,rx,ry,rz for position and tool orientation).")
@click.option("--uncertain", default=None, metavar="NAMES",
              help="URDF only: kinematic parameters the controller adapts, comma-separated: "
                   "o<i>_x, o<i>_y, o<i>_z (joint i's origin) and tool_x, tool_y, tool_z.")
@click.option("--name", default=None, help="URDF only: the robot's name (a C identifier; "
                                           "default: the URDF's, made one).")
@click.option("--spec-out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write a YAML spec: of a URDF, the spec read from it (edit it and pass it "
                   "to codegen instead of the URDF); with --identified, SPEC with the "
                   "identified link parameters (and no package is made).")
@click.option("--identified", type=click.Path(dir_okay=False, path_type=Path), default=None,
              metavar="FILE",
              help="An identified.yaml of hil-run identify --method pc-wls for this spec: "
                   "--spec-out gets its physically consistent link parameters (mass, COM, "
                   "inertia, friction).")
def main(spec: Path, out: Path | None, precision: str, check: bool, verbose: bool,
         base: str | None, tip: str | None, task: str | None, uncertain: str | None,
         name: str | None, spec_out: Path | None, identified: Path | None) -> None:
    """Derive the model of SPEC (a robots/*.yaml file, or a URDF with --base/--tip)
    and emit its package.

    \b
    Other commands (each has its own --help; codegen --help lists them):
      codegen verify DIR    check a generated package against its spec
      codegen fmu DIR ...   its plant or controller as an FMI 2.0 FMU
      codegen examples      the example arms shipped; codegen example NAME prints one

    The package holds kernels.c/.h (double), kernels_lanes.c (the double kernels four
    states at a time, for batches on the host) and kernels_float.c/.h (float, no double
    arithmetic), controller.c/.h and controller_float.c/.h (RV, RVS, baseline),
    plant_step.c/.h (compiled plant: RK4/5/6 steps), firmware/ (protocol, POSIX and C2000 HALs,
    Makefile), plant.py (numpy plant), functions.casadi (CasADi functions of q) and
    manifest.json. Output is written atomically: a failed run leaves any existing package
    untouched. Regenerating keeps what you added to a package (a build/ folder, notes)
    and never overwrites a file of codegen's you edited (it refuses, naming the file).

    \b
    Examples:
      codegen example planar3 > myarm.yaml && codegen myarm.yaml
      codegen robots/planar3.yaml
      codegen arm.urdf --base base_link --tip tool0 --out generated/arm
      codegen myarm.yaml --identified myarm-id.yaml --spec-out myarm-identified.yaml
    """
    from contract.located import InputError

    from .emit.package_files import PackageError, diff_package, write_package
    from .spec import SpecError, load_spec, parse_spec

    urdf_only = {"--base": base, "--tip": tip, "--task": task, "--uncertain": uncertain,
                 "--name": name, "--spec-out": spec_out if identified is None else None}
    is_urdf = spec.suffix.lower() == ".urdf"
    if identified is not None and (spec_out is None or check):
        click.echo("codegen: --identified writes a spec: give --spec-out NEW.yaml (and not "
                   "--check)", err=True)
        sys.exit(2)
    given = [k for k, v in urdf_only.items() if v is not None]
    if given and not is_urdf:
        click.echo(f"codegen: {', '.join(given)} apply to a URDF input only; {spec} is a "
                   "spec file (put those in the spec)", err=True)
        sys.exit(2)
    try:
        if is_urdf:
            from .spec.urdf import spec_text

            text = spec_text(spec, base, tip, name, _split(task), _split(uncertain))
            # errors point into the YAML read from it; the package names the URDF
            robot = replace(parse_spec(text, f"{spec} (read as a spec)"), path=str(spec))
            if spec_out is not None and identified is None:
                _write_spec(spec_out, text)
        else:
            robot = load_spec(spec)
            text = spec.read_text(encoding="utf-8") if identified is not None else ""
        if identified is not None:
            from .spec.from_identified import identified_spec

            _write_spec(spec_out, identified_spec(text, robot, identified, str(spec)),
                        f"{spec_out} ({robot.name} with {identified.name}'s parameters)")
            return
    except SpecError as exc:
        click.echo(f"codegen: {spec} is not a valid robot spec:", err=True)
        for problem in exc.problems:
            click.echo(f"  {problem}", err=True)
        sys.exit(2)
    except InputError as exc:
        click.echo(f"codegen: {spec} cannot be read as a URDF arm:", err=True)
        for problem in exc.problems:
            click.echo(f"  {problem}", err=True)
        sys.exit(2)
    out = out if out is not None else Path("generated") / robot.name
    click.echo(f"codegen: {robot.name} ({robot.n} joints, task {', '.join(robot.task)})",
               err=True)

    model, files = _derive(robot, spec, precision, verbose)
    if check:
        stale = diff_package(files, out)
        if stale:
            click.echo(f"codegen --check: {out} is stale; these files differ:", err=True)
            for rel in stale:
                click.echo(f"  {out / rel}", err=True)
            click.echo(f"  regenerate with: codegen {spec} --out {out}", err=True)
            sys.exit(1)
        click.echo(f"codegen --check: {out} is up to date ({len(files)} files)", err=True)
        return
    _written(lambda: write_package(files, out), PackageError,
             f"{out}/ ({', '.join(sorted(files))})")


def _warn_unresolved(files: dict[str, bytes]) -> None:
    """Say which joints' Coulomb friction the generated plant cannot hold at rest."""
    import json

    said = json.loads(files["manifest.json"])["plant_step"].get("coulomb_unresolved") or {}
    for joint, jump in said.items():
        click.echo(f"codegen: warning: {joint}'s Coulomb friction over its inertia changes "
                   f"its speed by up to {jump:.3g} (rad/s, m/s sliding) in one step of "
                   "the plant's explicit integration: the generated plant cannot hold it "
                   "at rest (it settles at a spurious speed of about that size; runs of it, "
                   "and identification from them, are wrong on that joint). Give the joint "
                   "its rotor inertia (the motor's, through the gear: a heavier link "
                   "inertia in the spec), a smooth Coulomb friction (friction."
                   "coulomb_width), or simulate it with --plant mujoco, whose friction is a "
                   "constraint", err=True)


def _derive(robot, spec: Path, precision: str, verbose: bool):
    """The model and the package's files, with a progress bar; exit 2 (nothing written)
    for an arm that is not well posed."""
    from .emit.package_files import RENDER_STEPS, ModelError, render_package
    from .progress import Progress
    from .robot_model import MODEL_TICKS, build_model

    t0 = time.perf_counter()
    done: list[tuple[str, float]] = []
    # one bar over the named steps and, within the base parameters, the regrouping and
    # the kernel step, ticks as their pieces are done
    with click.progressbar(length=MODEL_TICKS + RENDER_STEPS + 16, label="  deriving",
                           file=sys.stderr, show_eta=False) as bar:
        live = sys.stderr.isatty()  # a log gets the bar's label once, not every step

        def on_step(name: str, seconds: float) -> None:
            done.append((name, seconds))
            if live:
                bar.label = f"  {name} done"

        progress = Progress(on_step=on_step, on_tick=bar.update)
        model = build_model(robot, progress)
        if live:
            bar.label = "  emitting"
        try:
            files = render_package(model, precision, progress)
        except ModelError as exc:
            bar.render_finish()
            click.echo(f"\ncodegen: {spec}: nothing written, the arm is not well posed:",
                       err=True)
            for problem in exc.problems:
                click.echo(f"  {problem}", err=True)
            sys.exit(2)
        bar.update(bar.length - bar.pos)
    _warn_unresolved(files)
    for name, value in zip(model.spec.uncertain, model.A_K, strict=True):
        if float(value) == 0.0:
            click.echo(f"codegen: warning: the uncertain length {name} is 0 in the spec: "
                       "estimates given as a scale of the truth (estimates.a_k.scale) leave "
                       "it at 0, and its adaptation starts from nothing to scale; give its "
                       "true value, or leave it out of `uncertain`", err=True)
    if verbose:
        for name, seconds in done:
            click.echo(f"  {seconds:7.2f} s  {name}", err=True)
        click.echo(f"  {len(model.A_D)} base parameters, {len(model.A_K)} kinematic "
                   f"parameters; {time.perf_counter() - t0:.1f} s in all", err=True)
    return model, files


# the commands besides generating a package, imported only when asked for (verify
# imports SymPy and CasADi)
COMMANDS = {"verify": ("generator.verify.check", "verify"),
            "fmu": ("generator.fmu.cli", "fmu"),
            "examples": ("generator.examples", "examples"),
            "example": ("generator.examples", "example")}


class _SpecFirst(click.Group):
    """``codegen SPEC ...`` generates (the ``generate`` command): a first word that names
    no command is the spec; ``codegen COMMAND ...`` runs the command."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return ["generate", *COMMANDS]

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name == "generate":
            return main
        if name not in COMMANDS:
            return None
        import importlib

        module, attr = COMMANDS[name]
        return getattr(importlib.import_module(module), attr)

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        if args and args[0] not in (*self.list_commands(ctx), "-h", "--help", "--version"):
            args = ["generate", *args]
        return super().parse_args(ctx, args)


@click.group(cls=_SpecFirst, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="manipgen", prog_name="codegen")
def codegen() -> None:
    """Robot spec -> verified C kernels, controllers, firmware, numpy plant and manifest.

    \b
    codegen SPEC [OPTIONS]   derive SPEC's model and write its package (the generate
                             command: codegen generate --help)
    codegen COMMAND ...      one of the commands below (each has its own --help)
    """


def entry() -> None:
    """Console script ``codegen``."""
    codegen.main(prog_name="codegen")


if __name__ == "__main__":  # pragma: no cover
    entry()
