"""``hil-run identify``: the arm's base parameters from logged runs or a CSV."""

from __future__ import annotations

from pathlib import Path

import click

from ..package import load_package
from .common import guard, refuse_existing, write_text


@click.command("identify")
@click.argument("sources", nargs=-1, required=True,
                type=click.Path(exists=True, path_type=Path))
@click.option("--robot", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="The arm's generated package (its inverse-dynamics regressor).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("identified.yaml"), show_default=True,
              help="The parameters file to write (never over a file without --force).")
@click.option("--method", type=click.Choice(["ols", "wls", "pc-wls"]), default="wls",
              show_default=True,
              help="ols: ordinary least squares; wls: each joint weighted by its own "
                   "noise (estimated from the OLS residuals); pc-wls: WLS over physically "
                   "consistent link parameters (a semidefinite program, cvxpy).")
@click.option("--cutoff", type=float, default=None, metavar="HZ",
              help="Low-pass cutoff of the zero-phase filter before differentiating "
                   "(default: a tenth of the sampling rate).")
@click.option("--decimate", type=click.IntRange(1, 1000), default=None, metavar="K",
              help="Keep every K-th sample after filtering (default: sampling rate / (2 "
                   "cutoff), so that the kept samples' noise is uncorrelated).")
@click.option("--force", is_flag=True, help="Replace --out if it exists.")
@guard
def identify(sources, robot, out, method, cutoff, decimate, force):
    """Identify the base parameters a_d of ROBOT from SOURCES: run folders (any mode:
    their q, q_dot, tau) or CSV files of a real arm with a header row naming columns t,
    q1..qn, tau1..taun and optionally q_dot1..q_dotn (s, rad or m, N m or N). Writes
    identified.yaml (values, standard deviations, condition, residuals); a scenario
    starts from it with `estimates: {a_d: {file: identified.yaml}}`.

    \b
    Examples:
      hil-run identify runs/exc-rv-sil --robot generated/planar3 --out planar3-id.yaml
      hil-run identify arm_log.csv --robot generated/myarm --method ols --cutoff 20
    """
    from ..identify import identify as solve
    from ..identify import load_samples
    from ..identify.solve import to_yaml

    refuse_existing(out, force)
    pkg = load_package(robot)
    samples = load_samples(list(sources), pkg, cutoff, decimate)
    result = solve(pkg, samples, method)
    truth = {e["name"]: float(e["value"]) for e in pkg.manifest["a_d"]}
    click.echo(f"{method.upper()} on {samples.count} samples of {pkg.name}: condition "
               f"{result.condition:.3g}, residual RMS "
               + ", ".join(f"{v:.3g}" for v in result.residual_rms) + " N m")
    click.echo(f"{'param':8s} {'value':>14s} {'std':>11s} {'spec value':>14s}")
    for name, v, sd in zip(result.names, result.values, result.std, strict=True):
        click.echo(f"{name:8s} {v:14.6g} {sd:11.3g} {truth[name]:14.6g}")
    write_text(out, to_yaml(pkg, result, samples.sources))
    click.echo(f"hil-run: wrote {out}", err=True)


@click.command("calibrate")
@click.argument("sources", nargs=-1, required=True,
                type=click.Path(exists=True, path_type=Path))
@click.option("--robot", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="The arm's generated package (its forward kinematics in a_k).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("calibrated.yaml"), show_default=True,
              help="The lengths file to write (never over a file without --force).")
@click.option("--force", is_flag=True, help="Replace --out if it exists.")
@guard
def calibrate(sources, robot, out, force):
    """Calibrate ROBOT's uncertain lengths a_k from SOURCES: run folders (their q and x)
    or CSV files of joint angles and measured tool positions (a laser tracker's), with a
    header row naming q1..qn and the task's position coordinates (x, y, z; m). Writes
    calibrated.yaml (values, standard deviations); a scenario starts from it with
    `estimates: {a_k: {file: calibrated.yaml}}`.

    \b
    Example:
      hil-run calibrate tracker.csv --robot generated/scara4 --out scara4-lengths.yaml
    """
    from ..identify.calibrate import calibrate as fit
    from ..identify.calibrate import load_poses, to_yaml

    refuse_existing(out, force)
    pkg = load_package(robot)
    q, x = load_poses(list(sources), pkg)
    c = fit(pkg, q, x)
    truth = {e["name"]: float(e["value"]) for e in pkg.manifest["a_k"]}
    click.echo(f"{c.samples} poses of {pkg.name}: residual RMS {c.residual_rms:.3g} m, "
               f"condition {c.condition:.3g}")
    for name, v, sd in zip(c.names, c.values, c.std, strict=True):
        click.echo(f"{name:10s} {v:14.8g} +- {sd:.3g} m (spec {truth[name]:.8g})")
    write_text(out, to_yaml(pkg, c, [str(s) for s in sources]))
    click.echo(f"hil-run: wrote {out}", err=True)
