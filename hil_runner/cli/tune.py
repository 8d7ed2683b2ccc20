"""``hil-run tune`` and ``export-config``: a scenario's gains as numbers, and as C."""

from __future__ import annotations

from pathlib import Path

import click

from ..package import RunnerError
from .common import (
    controller_option,
    guard,
    robot_option,
    scenario_option,
    setup,
    write_text,
)


def _ours(path: Path) -> bool:
    """A config file export-config wrote (its first comment says so)."""
    from ..link.config_export import MARK

    try:
        if path.is_symlink() or not path.is_file():
            return False
        with path.open("rb") as f:
            return MARK.encode() in f.read(400)
    except OSError:
        return False


@click.command()
@robot_option
@scenario_option("Its gains may be normalised (gains: auto, K: {bandwidth: ...}, Gamma_d: "
                 "{rate: ...}).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the scenario with every gain as plain numbers to this file (never "
                   "over an existing one).")
@guard
def tune(robot, scenario, out):
    """Show the gains a scenario resolves to on this arm (normalised forms turned into
    matrices from the model, docs/controllers.md "Gains that carry over"), and with
    --out write the scenario with those numbers, to freeze or edit them.

    \b
    Example:
      hil-run tune --scenario scara4-auto --out scara4-frozen.yaml
    """
    import numpy as np

    from contract.laws import LAW

    from ..scenario import tuning

    s = setup(robot, scenario)
    pkg, sc = s.pkg, s.scenario
    names = {"Gamma_d": pkg.a_d_names, "Gamma_k": pkg.a_k_names}
    for kind, cfg in sc.configs.items():
        click.echo(f"{kind.upper()} ({sc.name} on {pkg.name}):")
        for name in LAW[kind].gains if kind in LAW else ():
            value = np.asarray(getattr(cfg, name), dtype=float)
            if value.ndim == 0:
                click.echo(f"  {name:8s} {float(value):.6g}")
                continue
            diag = np.diag(value) if value.size else value
            labels = names.get(name) or [str(i + 1) for i in range(len(diag))]
            cells = ", ".join(f"{lb} {x:.4g}" for lb, x in zip(labels, diag, strict=True))
            off = "" if np.array_equal(value, np.diag(diag)) else " (+ off-diagonal)"
            click.echo(f"  {name:8s} {cells}{off}")
    if out is not None:
        if out.exists():
            raise RunnerError(f"{out} exists; choose another --out (nothing is overwritten)")
        write_text(out, tuning.replace_gains(sc.path.read_text(), tuning.gains_block(sc.configs)))
        click.echo(f"hil-run: wrote {out} (the scenario with these gains as numbers)", err=True)


@click.command("export-config")
@robot_option
@scenario_option()
@controller_option
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("."),
              show_default=True, help="Folder for the files written.")
@click.option("--format", "fmt", type=click.Choice(["c", "json"]), default="c",
              show_default=True,
              help="c: <robot>_config.c/.h for the firmware; json: "
                   "<robot>_<controller>_config.json for codegen fmu --config.")
@click.option("--force", is_flag=True, help="Replace config files written before.")
@guard
def export_config(robot, scenario, controller, out, fmt, force):
    """Write the scenario's controller config as C (<robot>_config.c/.h): a const
    <robot>_ctrl_config_t with every gain commented with its unit. Build the firmware
    with it (make -C <package>/firmware host BOOT_CONFIG=<out>/<robot>_config.c) and it
    boots configured; a CONFIG frame still overrides it. With --format json, the same
    config as JSON, for the controller FMU (codegen fmu --config).

    \b
    Examples:
      hil-run export-config --robot generated/planar3 --scenario paper --out cfg/
      hil-run export-config --robot generated/planar3 --format json --controller rvs
    """
    from ..link.config_export import config_json, config_sources

    s = setup(robot, scenario, [controller])
    make = config_json if fmt == "json" else config_sources
    files = make(s.pkg, s.scenario.configs[controller], s.scenario.name, controller)
    existing = [out / n for n in files if (out / n).exists() or (out / n).is_symlink()]
    if existing and not force:
        raise RunnerError(f"{', '.join(map(str, existing))} exist: pass --force to replace "
                          "them, or choose another --out")
    foreign = [p for p in existing if not _ours(p)]
    if foreign:
        raise RunnerError(f"{', '.join(map(str, foreign))} was not written by hil-run "
                          "export-config (a hand-written file?): it is never replaced, even "
                          "with --force; choose another --out or move it away")
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            write_text(out / name, text)
    except OSError as exc:
        raise RunnerError(f"cannot write into {out}: {exc.strerror or exc}") from None
    click.echo(f"hil-run: wrote {', '.join(str(out / n) for n in files)}", err=True)
