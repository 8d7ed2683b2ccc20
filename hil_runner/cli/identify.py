"""``hil-run identify``: the arm's base parameters from logged runs or a CSV;
``calibrate``: its uncertain lengths; ``excite``: a motion that excites them."""

from __future__ import annotations

from pathlib import Path

import click

from ..identify.choices import CRITERIA, CUTOFF_RULE, METHODS, described
from ..package import RunnerError, load_package
from .common import (
    Number,
    controller_option,
    guard,
    refuse_existing,
    robot_option,
    scenario_option,
    setup,
    stack_options,
    write_text,
)


def _fit_inputs(uses: str, default_out: str, writes: str):
    """SOURCES, --robot and --out of the commands that fit an arm's parameters to data
    (identify, calibrate)."""
    return stack_options(
        click.argument("sources", nargs=-1, required=True,
                       type=click.Path(exists=True, path_type=Path)),
        click.option("--robot", type=click.Path(file_okay=False, path_type=Path),
                     required=True, help=f"The arm's generated package ({uses})."),
        click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
                     default=Path(default_out), show_default=True,
                     help=f"The {writes} file to write (never over a file without "
                          "--force)."))


@click.command("identify")
@_fit_inputs("its inverse-dynamics regressor", "identified.yaml", "parameters")
@click.option("--method", type=click.Choice(list(METHODS)), default="wls",
              show_default=True, help=described(METHODS))
@click.option("--cutoff", type=float, default=None, metavar="HZ",
              help="Low-pass cutoff of the zero-phase filter before differentiating "
                   "(default: chosen from the data by blocked cross-validation, the "
                   "held-out torque error of each candidate said; for runs without "
                   f"sensor models, {CUTOFF_RULE}).")
@click.option("--decimate", type=click.IntRange(1, 1000), default=None, metavar="K",
              help="Keep every K-th sample after filtering (default: sampling rate / (2 "
                   "cutoff), so that the kept samples' noise is uncorrelated).")
@click.option("--validate", "validate", multiple=True,
              type=click.Path(exists=True, path_type=Path), metavar="RUN|CSV|BAG",
              help="Data not fitted: its torque predicted by the identified parameters "
                   "against the measured one, both through one scoring filter (twice the "
                   "motion's band) whatever --cutoff is (RMS per joint in --out, a figure "
                   "beside it). Repeatable.")
@click.option("--topic", default=None, metavar="TOPIC",
              help="A bag's or MCAP file's sensor_msgs/JointState topic (default: its only "
                   "one).")
@click.option("--columns", "columns", multiple=True, metavar="OURS=THEIRS[*SCALE]",
              help="A CSV's own column names: t, q<i>, q_dot<i>, tau<i>, q_ref<i> each "
                   "from a column of the file, times SCALE (a number, or deg, milli, "
                   "micro); {i} (1..n) and {joint} (the spec's joint names) expand per "
                   "joint. Repeatable or comma-separated, e.g. --columns "
                   "'t=stamp_ms*milli,q{i}=pos_{joint}*deg,tau{i}=effort_{joint}'.")
@click.option("--torque", "torque", type=click.Choice(["measured", "held"]),
              default="measured", show_default=True,
              help="What a CSV's, .mat file's or bag's torque is: a sensor's reading at "
                   "each sample (measured), or a controller's command held over each "
                   "period (held: the mean of each sample and the one before it is "
                   "fitted, as for run folders, where taking the command itself lags half "
                   "a period).")
@click.option("--min-speed", "min_speed", default=None, metavar="V[,V...]",
              help="Leave out each joint's samples slower than V (rad/s, m/s; one for all "
                   "joints or one per joint), where a sign(q_dot) Coulomb friction does "
                   "not describe a joint near rest (default: found from a first fit's "
                   "misfit of the slow samples, on joints whose friction has a sign; 0 "
                   "for all: keep every sample).")
@click.option("--force", is_flag=True, help="Replace --out (and its figure) if they exist.")
@guard
def identify(sources, robot, out, method, cutoff, decimate, validate, topic, columns,
             torque, min_speed, force):
    """Identify the base parameters a_d of ROBOT from SOURCES: run folders (any mode:
    their q, q_dot, tau), CSV files of a real arm with a header row naming columns t,
    q1..qn, tau1..taun and optionally q_dot1..q_dotn (s, rad or m, N m or N; other
    names through --columns), .mat files with variables t (N), q and tau (N x n),
    optionally q_dot, or ROS 1 / ROS 2 bags and MCAP files of sensor_msgs/JointState
    (joints matched by the spec's joint_name; rosbags needed). Real logs are read as
    they are: the nominal rate detected and unevenly sampled stretches resampled onto
    it, stale repeated torque samples taken as missing, the log split at gaps; all of
    it said. Writes identified.yaml (values, standard deviations if the model is right
    and over time blocks, condition, residuals, the cutoff's choice); a scenario
    starts from it with `estimates: {a_d: {file: identified.yaml}}`. For --method iv
    a CSV also names q_ref1..q_refn (the reference motion); a run folder's is its
    scenario's tracked exactly, or on a redundant arm the run re-run in SIL with ideal
    sensors; a .mat file's its q_ref variable.

    \b
    Examples:
      hil-run identify runs/exc-rv-sil --robot generated/planar3 --out planar3-id.yaml
      hil-run identify arm_log.csv --robot generated/myarm --method ols --cutoff 20
      hil-run identify run.bag --topic /joint_states --robot generated/myarm
    """
    from ..identify import identify as solve
    from ..identify.load import load_samples, validation_samples
    from ..identify.quality import warnings
    from ..identify.solve import to_yaml
    from ..identify.sources import column_map
    from ..identify.validate import figure, predicted

    png = out.with_name(out.stem + "-validation.png")
    refuse_existing(out, force)
    if validate:
        refuse_existing(png, force)
    pkg = load_package(robot)
    names = column_map(list(columns), pkg.n, list(pkg.joint_names)) if columns else None

    def progress(fc: float, err) -> None:
        click.echo(f"  cutoff {fc:8.3g} Hz: held-out torque error "
                   + ", ".join(f"{100 * e:.3g}" for e in err) + " % per joint", err=True)

    if cutoff is None:
        click.echo("hil-run: choosing the cutoff by blocked cross-validation", err=True)
    held = torque == "held"
    samples = load_samples(list(sources), pkg, cutoff, decimate, method == "iv", topic,
                           names, progress, held)
    result = solve(pkg, samples, method, min_speed=_speeds(min_speed))
    check = None
    if validate:
        check = predicted(pkg, validation_samples(list(validate), pkg, topic, names, held),
                          result)
    # the files first: a console that goes away (| head) must not cost what was computed
    write_text(out, to_yaml(pkg, result, samples.sources, check, samples.filtering,
                            samples))
    if check is not None:
        figure(pkg, check, png)
    _tell(pkg, method, samples, result, check)
    for text in warnings(pkg, result, check, reads=[r for *_, r in samples.filtering]):
        click.echo(f"hil-run: warning: {text}", err=True)
    click.echo(f"hil-run: wrote {out}" + (f", {png}" if check is not None else ""), err=True)


def _ordinal(k: int) -> str:
    """1st, 2nd, 3rd, 4th, ... 11th, 12th, 13th, ... 21st, 22nd, 23rd ("every 23th")."""
    if k == 1:
        return "single"  # every single sample
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def _speeds(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise RunnerError(f"--min-speed {text!r}: a number, or one per joint apart by "
                          "commas (rad/s, m/s)") from None


def _tell(pkg, method: str, samples, result, check) -> None:
    """identify's console: how the data was read and filtered, the fit, the table."""
    for name, rep in zip(samples.sources, samples.logs, strict=True):
        if not rep.clean:
            click.echo(f"{name}: {rep.sentence()}", err=True)
    cuts = sorted({f"{fc:.3g} Hz, every {_ordinal(k)} sample kept"
                   for fc, k, _ in samples.filtering})
    click.echo(f"filtered at {'; '.join(cuts)} ({samples.choice.why})", err=True)
    if any(read == "sensed" for *_, read in samples.filtering):
        click.echo("read what the runs' sensors read (q_sensed, q_dot_sensed, tau_sensed of "
                   "log.npz), not the simulated truth", err=True)
    click.echo(f"{method.upper()} on {samples.count} samples of {pkg.name}: condition "
               f"{result.condition:.3g}, residual RMS "
               + ", ".join(f"{v:.3g}" for v in result.residual_rms) + " N m")
    v, left, why = result.near_rest
    if left.any():
        click.echo("left out near rest (--min-speed: " + why + "): " + ", ".join(
            f"{j} under {x:.3g} ({100 * k / result.samples:.2g} %)"
            for j, x, k in zip(pkg.joint_names, v, left, strict=True) if k), err=True)
    held = dict(samples.choice.table).get(samples.choice.cutoff)
    if held is not None:
        click.echo("held-out torque error (cross-validation, not fitted): "
                   + ", ".join(f"{100 * v:.3g}" for v in held) + " % of each joint's RMS "
                   "torque")
    truth = dict(zip(pkg.a_d_names, pkg.a_d_values, strict=True))
    boot = result.boot if result.boot is not None else [float("nan")] * len(result.names)
    click.echo(f"{'param':8s} {'value':>14s} {'std':>11s} {'std boot':>11s} "
               f"{'spec value':>14s}")
    for name, v, sd, b in zip(result.names, result.values, result.std, boot, strict=True):
        click.echo(f"{name:8s} {v:14.6g} {sd:11.3g} {b:11.3g} {truth[name]:14.6g}")
    click.echo("std: if the model is right and the residuals are the sensors' noise; std "
               "boot: the spread over fits to time blocks drawn again (block bootstrap)",
               err=True)
    if check is not None:
        click.echo(f"validation (not fitted, scored at {check.cutoff:.3g} Hz): torque "
                   "prediction error RMS " + ", ".join(f"{v:.3g}" for v in check.rms)
                   + " N m, " + ", ".join(f"{100 * v:.2g} %" for v in check.relative)
                   + " of each joint's RMS torque")


@click.command("calibrate")
@_fit_inputs("its forward kinematics in a_k", "calibrated.yaml", "lengths")
@click.option("--noise", type=Number(0.0, 1.0), default=None, metavar="M",
              help="The tracker's noise (m, one standard deviation per coordinate): a "
                   "residual far above it is warned about.")
@click.option("--force", is_flag=True, help="Replace --out if it exists.")
@guard
def calibrate(sources, robot, out, noise, force):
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
    from ..identify.calibrate import load_poses, to_yaml, warnings

    refuse_existing(out, force)
    pkg = load_package(robot)
    q, x = load_poses(list(sources), pkg)
    c = fit(pkg, q, x)
    truth = dict(zip(pkg.a_k_names, pkg.a_k_values, strict=True))
    write_text(out, to_yaml(pkg, c, [str(s) for s in sources]))  # first: see identify
    click.echo(f"{c.samples} poses of {pkg.name}: residual RMS {c.residual_rms:.3g} m, "
               f"condition {c.condition:.3g}")
    for name, v, sd in zip(c.names, c.values, c.std, strict=True):
        click.echo(f"{name:10s} {v:14.8g} +- {sd:.3g} m (spec {truth[name]:.8g})")
    for text in warnings(pkg, c, noise):
        click.echo(f"hil-run: warning: {text}", err=True)
    click.echo(f"hil-run: wrote {out}", err=True)


@click.command("excite")
@robot_option
@scenario_option("Its circle is what the excitation is compared with; its start pose is "
                 "the excitation's centre, its gains, estimates, safety and plant carry "
                 "over.")
@controller_option
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
              default=Path("excite.yaml"), show_default=True,
              help="The scenario to write; beside it NAME-report.md and NAME.png (never "
                   "over a file without --force).")
@click.option("--harmonics", type=click.IntRange(1, 32), default=5, show_default=True,
              help="Harmonics K of the Fourier series per joint.")
@click.option("--period", type=Number(0.1, 3600.0), default=10.0, show_default=True,
              metavar="S", help="Fundamental period T (s): the harmonics are k / T Hz.")
@click.option("--periods", type=click.IntRange(1, 1000), default=2, show_default=True,
              help="Periods the written scenario runs (its duration).")
@click.option("--criterion", type=click.Choice(list(CRITERIA)), default="cond",
              show_default=True, help=described(CRITERIA))
@click.option("--share", type=Number(0.01, 1.0), default=0.5, show_default=True,
              help="Of each velocity and torque limit, the share the motion may take (the "
                   "rest is the controller's, to track).")
@click.option("--seed", type=click.IntRange(0, 2 ** 31 - 1), default=0, show_default=True,
              help="Seed of the first guess's phases (another seed, another local optimum).")
@click.option("--max-iterations", type=click.IntRange(1, 10000), default=200,
              show_default=True, help="SLSQP iterations at most.")
@click.option("--hold-estimates", "hold", is_flag=True,
              help="Hold the dynamic estimates in the written scenario (Gamma_d 0): a fixed "
                   "controller while the data is logged. Adapting over a long, wide motion "
                   "can ruin a light link's loop (a PUMA 560's wrist); an arm whose "
                   "feedback gains are weak against gravity needs the adaptation to track.")
@click.option("--force", is_flag=True, help="Replace --out and its report if they exist.")
@guard
def excite(robot, scenario, controller, out, harmonics, period, periods, criterion, share,
           seed, max_iterations, hold, force):
    """Design an excitation for identification: each joint a finite Fourier series
    (Swevers et al.) optimised for the condition of the stacked inverse-dynamics
    regressor within the spec's position, velocity and torque limits, starting and
    ending at rest. The written scenario (trajectory type fourier) is run once with
    CONTROLLER in SIL; where it diverges or a joint outruns its velocity limit, the
    amplitudes are shrunk until it tracks.
    Writes the scenario, which sil, pil and hil run, a report of each base parameter's
    bound against the scenario's own circle, and a figure of the motion.

    \b
    Examples:
      hil-run excite --scenario paper --out exc.yaml
      hil-run sil --scenario exc.yaml --controller rv --out runs/exc
      hil-run identify runs/exc --robot generated/planar3 --out planar3-id.yaml
    """
    from ..identify.excite import SHRINK, design
    from ..identify.excite_check import tracked_design
    from ..identify.excite_report import figure, report
    from ..scenario.definitions import MAX_TURN_PER_PERIOD as MAX_TURN
    from ..scenario.definitions import RUN_NAME
    from ..scenario.fourier import highest_turn

    report_path = out.with_name(out.stem + "-report.md")
    png = out.with_name(out.stem + ".png")
    for path in (out, report_path, png):
        refuse_existing(path, force)
    name = out.stem if RUN_NAME.fullmatch(out.stem) else "excite"
    s = setup(robot, scenario, [controller])
    pkg, base = s.pkg, s.scenario
    # the loader's own bound, said before the optimisation rather than after it
    turn = highest_turn(harmonics, period, base.ts)
    if turn > MAX_TURN:
        raise RunnerError(f"{harmonics} harmonics of a {period:g} s period turn {turn:.3g} "
                          f"rad per control period ({base.ts:g} s), over {MAX_TURN}: "
                          "lengthen --period or lower --harmonics")

    def progress(i: int, f: float) -> None:
        if i == 1 or i % 10 == 0:
            click.echo(f"  iteration {i:4d}: criterion {f:.6g}", err=True)

    click.echo(f"hil-run: designing a {harmonics}-harmonic excitation of {pkg.name} "
               f"({criterion})", err=True)
    d = design(pkg, base, harmonics, period, criterion, seed, max_iterations, progress,
               (share, share))
    # checked on a file beside --out (its relative estimate files resolve as the final
    # one's will)
    d, text, tracked, failed = tracked_design(
        pkg, base, d, name, periods, controller, out.with_name(f".{out.name}.check"),
        lambda why: click.echo(f"  {controller.upper()} did not track it in SIL ({why}): "
                               f"amplitudes x {SHRINK}", err=True), hold)
    write_text(out, text)
    write_text(report_path, report(pkg, base.name, d, tracked, hold, failed))
    figure(pkg, d, png)
    click.echo(f"criterion {d.start:.4g} at the first guess, {d.iterations} SLSQP iterations"
               f" ({d.status})" + (f"; held back by {'; '.join(d.binding)}" if d.binding
                                   else ""), err=True)
    if failed:
        raise RunnerError(f"{failed} (written all the same: {out}, {report_path}, {png})")
    click.echo(f"condition of the column-scaled regressor: {d.base.condition:.3g} on "
               f"{base.name}'s circle, {d.realised.condition:.3g} on the excitation as "
               f"tracked; {controller.upper()} in SIL: mean position error "
               f"{1e3 * tracked.mean_error:.3g} mm, {tracked.saturated} steps saturated"
               + (f"; {tracked.note}" if tracked.note else ""))
    click.echo(f"hil-run: wrote {out}, {report_path}, {png}", err=True)
