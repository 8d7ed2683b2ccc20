"""``codegen fmu PACKAGE --part plant|controller --out NAME.fmu``.

Exit codes: 0 written; 2 bad input (package, part, config, output path) or a build
that failed (the compiler's message is shown).
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .build import PARTS, FmuError, build_fmu, read_config


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("package", type=click.Path(file_okay=False, path_type=Path))
@click.option("--part", type=click.Choice(PARTS), required=True,
              help="plant: the package's plant step (inputs tau; outputs q, q_dot, x, "
                   "x_dot); controller: the adaptive controller at its period (inputs the "
                   "measurements and the reference; outputs tau, flags, estimates).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="The .fmu file to write.")
@click.option("--precision", type=click.Choice(["double", "float"]), default="double",
              show_default=True,
              help="Controller only: the host's double build or the C2000's float build.")
@click.option("--config", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Controller only: a JSON object of config fields (gains, ts, initial "
                   "estimates, boxes) for the parameters' start values, e.g. from "
                   "`hil-run export-config --format json`; fields left out keep a neutral "
                   "default (K = I, no adaptation, the true parameters as estimates).")
@click.option("--force", is_flag=True, help="Replace --out if it exists.")
def fmu(package: Path, part: str, out: Path, precision: str, config: Path | None,
        force: bool) -> None:
    """Write PACKAGE's plant or controller as an FMI 2.0 co-simulation FMU (sources and
    a Linux 64-bit binary) for Simulink's FMU Import block, OpenModelica, Dymola or
    FMPy.

    \b
    Examples:
      codegen fmu generated/planar3 --part plant --out planar3_plant.fmu
      codegen fmu generated/planar3 --part controller --config rv.json --out rv.fmu
    """
    from contract.manifest import ManifestError, read_manifest

    try:
        if config is not None and part != "controller":
            raise FmuError("--config sets the controller's parameters; the plant takes none")
        cfg = None
        if config is not None:
            try:
                cfg = read_config(config, read_manifest(package))
            except ManifestError as exc:
                raise FmuError(str(exc)) from None
        written = build_fmu(package, part, out, precision, cfg, force)
    except FmuError as exc:
        click.echo(f"codegen fmu: {exc}", err=True)
        sys.exit(2)
    click.echo(f"codegen fmu: wrote {written}", err=True)
