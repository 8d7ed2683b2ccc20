"""``hil-run``: closed-loop validation of a generated package (SIL, PIL, HIL).

Exit codes (also in --help and the README): 0 done (a diverged run is a finding, still
0 unless --fail-on-diverge); 1 the run could not be completed (link lost, firmware
died, build failed; what was simulated is written); 2 bad input (package, scenario,
paths, ports); 3 diverged with --fail-on-diverge; 130 SIGINT; 143 SIGTERM (both write
what was simulated first).
"""

from __future__ import annotations

import contextlib
import functools
import signal
import sys
from pathlib import Path

import click

from contract.manifest import KINDS

from .package import RunnerError, load_package

CONTROLLER = click.Choice(list(KINDS))
EXIT_DIVERGED = 3
EXIT_CODES = """\b
Exit codes:
  0    done (a diverged run is a finding, still 0 without --fail-on-diverge)
  1    the run could not be completed: link lost, firmware died, build failed
       (what was simulated is written, marked interrupted)
  2    bad input: package, scenario, paths, ports, options
  3    the run diverged and --fail-on-diverge was given
  130  SIGINT (Ctrl-C), 143 SIGTERM: what was simulated is written first"""


def _on_sigterm(signum, frame):  # noqa: ARG001
    from .loop import Interrupted

    raise Interrupted("terminated by SIGTERM", 143)


def _exit_code(log, summary: dict, fail_on_diverge: bool) -> int:
    if log.interrupted:
        return log.exit_code or 1
    if fail_on_diverge and summary["diverged"]["diverged"]:
        return EXIT_DIVERGED
    return 0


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
                     help="rv: reference velocity; rvs: reference velocity with "
                          "separation; baseline: task-space PD + gravity "
                          "(docs/controllers.md)."),
        click.option("--scenario", default="paper", show_default=True,
                     help="Scenario file (trajectory, gains, estimates, plant options), or "
                          "the name of a shipped one: paper, paper-literal, scara4-circle, "
                          "puma560-circle, scara4-auto, ur5-pose (a UR5 from its URDF, "
                          "docs/pose.md)."),
        click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
                     help="Seconds to run (default: the scenario's)."),
        click.option("--out", type=click.Path(path_type=Path), default=None,
                     help="Run folder (default: runs/<scenario>-<controller>-<mode>)."),
        click.option("--force", is_flag=True, help="Replace an earlier run in --out."),
        click.option("--quiet", "-q", is_flag=True, help="No progress bar."),
        click.option("--fail-on-diverge", is_flag=True,
                     help=f"Exit {EXIT_DIVERGED} when the run diverges (for CI gates)."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


@click.group(context_settings={"help_option_names": ["-h", "--help"]}, epilog=EXIT_CODES)
@click.version_option(package_name="manipgen")
def main() -> None:
    """Close the loop between a generated controller and its plant.

    \b
    sil      controller compiled as a shared library (ctypes), plant in C or Python
    pil      host-built firmware on a pseudo-terminal, the real wire protocol
    hil      the board's firmware over a serial port, real-time pacing
    compare  side-by-side tables, figures and the paper's claims for several runs
    sweep    robustness: many SIL runs with gains, estimates, payload, noise varied
    tune     the gains a scenario resolves to on an arm (normalised forms, gains: auto)

    Reads only generated/<name>/ (manifest.json, C sources, plant.py), never the
    generator's internals. Every run writes runs/<name>/: log.npz, summary.json,
    tables.md and figures (fig4..fig7 *.png).
    """


def _setup(robot: Path, scenario_path: str,  controller: str, mode: str, out: Path | None,
           force: bool):
    from .output import check_target
    from .scenario import load_scenario, resolve_scenario

    pkg = load_package(robot)
    scenario_path = resolve_scenario(scenario_path)
    scenario = load_scenario(scenario_path, pkg)
    if controller not in scenario.configs:
        raise RunnerError(f"{scenario_path} has no gains for {controller} (gains.{controller}):"
                          f" add them, or pick one of {', '.join(scenario.configs)}")
    out = out or Path("runs") / f"{scenario.name}-{controller}-{mode}"
    check_target(out, force)
    return pkg, scenario, out


def _guard(fn):
    """Turn the runner's own errors into a message and exit 2, never a traceback; a
    SIGTERM ends a run like Ctrl-C does (what was simulated is written, exit 143)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from .loop import Interrupted

        try:
            signal.signal(signal.SIGTERM, _on_sigterm)
        except ValueError:  # not the main thread (tests): leave SIGTERM alone
            pass
        try:
            return fn(*args, **kwargs)
        except RunnerError as exc:
            _fail(exc, 2)
        except Interrupted as exc:  # before the loop started: nothing to write
            _fail(exc, exc.exit_code)
        except KeyboardInterrupt:
            _fail("interrupted by SIGINT (Ctrl-C) before the run started", 130)
    return wrapper


def _plant_option(fn):
    return click.option("--plant", "plant_kind", type=click.Choice(["c", "python"]), default="c",
                        show_default=True,
                        help="Compiled plant step (fast) or plant.py (readable).")(fn)


@main.command(epilog=EXIT_CODES)
@common_options
@click.option("--precision", type=click.Choice(["double", "float"]), default="double",
              show_default=True, help="Controller build: double (host) or float (C2000's).")
@_plant_option
@click.option("--loop", type=click.Choice(["auto", "c", "python"]), default="auto",
              show_default=True, help="The closed loop in C (no Python per period, the same "
              "numbers) or in Python; auto: C where it covers the run (compiled plant, no "
              "sensor noise or encoder, no turning tool).")
@_guard
def sil(robot, controller, scenario, duration, out, force, quiet, fail_on_diverge, precision,
        plant_kind, loop):
    """Software in the loop: the generated controller via ctypes against the plant."""
    from .api import sil_parts
    from .runs import closed_loop, finish, one_line

    pkg, sc, out = _setup(robot, scenario, controller, "sil", out, force)
    from .cloop import covers

    duration = duration or sc.duration
    in_c = loop == "c" or (loop == "auto" and covers(pkg, sc, duration, plant_kind))
    if loop == "c" and not covers(pkg, sc, duration, plant_kind):
        raise RunnerError("--loop c runs the compiled plant without sensor noise, encoder "
                          "quantisation or a turning tool (trajectory.spin): use --loop "
                          "python")
    # the C loop steps its own plant: the per-period binding is not compiled for it (a
    # big arm's plant_step.c takes seconds)
    ctrl, plant = sil_parts(pkg, sc, controller, precision, None if in_c else plant_kind)
    log, wall = closed_loop(pkg, sc, ctrl, plant, duration, f"SIL {controller} {sc.name}",
                            quiet, c_loop=in_c)
    summary = finish(pkg, sc, log, wall, controller, "sil", precision, out, force,
                     {"plant": plant_kind, "loop": "c" if in_c else "python"}, duration)
    click.echo(one_line(summary))
    click.echo(f"hil-run: wrote {out}/ (summary.json, log.npz, tables.md, figures)", err=True)
    sys.exit(_exit_code(log, summary, fail_on_diverge))


def _inject_option(fn):
    fn = click.option("--inject", default="", metavar="KIND=P,...",
                      help="Fault injection on the link, both ways: drop, corrupt, duplicate, "
                           "reorder, garbage (fractions of frames), e.g. drop=0.01,corrupt=0.01."
                      )(fn)
    fn = click.option("--seed", type=int, default=0, show_default=True,
                      help="Seed of the fault injection.")(fn)
    fn = click.option("--timeout", type=click.FloatRange(min=0.001), default=0.05,
                      show_default=True, help="Seconds to wait for each answer before a retry.")(fn)
    fn = click.option("--telemetry-every", type=click.IntRange(1, 1_000_000), default=1,
                      show_default=True, help="The firmware sends TELEMETRY (the estimates) "
                      "every K-th period only; the log holds them in between.")(fn)
    fn = click.option("--on-target-trajectory", is_flag=True,
                      help="The firmware computes the reference (the scenario's circle): "
                           "MEASUREMENT carries only t, q, q_dot, x, x_dot.")(fn)
    return fn


def _parse_inject(text: str) -> dict[str, float]:
    kinds = ("drop", "corrupt", "duplicate", "reorder", "garbage")
    out: dict[str, float] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, _, value = item.partition("=")
        try:
            p = float(value)
        except ValueError:
            p = -1.0
        if key not in kinds or not 0.0 <= p <= 0.5:
            raise RunnerError(f"--inject {item!r}: expected KIND=P with KIND one of "
                              f"{', '.join(kinds)} and 0 <= P <= 0.5")
        out[key] = p
    return out


def _check_on_target(sc, on_target: bool) -> None:
    """The firmware's on-target x_d is a circle with held coordinates: a turning tool
    (trajectory.spin) is refused before anything starts."""
    if on_target and sc.trajectory.spin is not None:
        _fail(RunnerError(f"{sc.path}: --on-target-trajectory computes a circle with its "
                          "held coordinates on the target, and this scenario's "
                          "trajectory.spin turns the orientation too: drop the flag (the "
                          "runner then sends x_d every period) or the spin"), 2)


def _over_link(pkg, sc, controller, duration, out, force, quiet, transport, mode, inject,
               seed, timeout, pace, fw_stop=None, plant=None, plant_kind="c",
               fail_on_diverge=False, configure=True, budget=None, telemetry_every=1,
               on_target=False):
    """Shared by pil and hil: hello, config, the loop, counters from both ends. ``plant``
    is built by the caller before the firmware or the port is started, so nothing is
    compiled while the other end waits."""
    from .link import FaultInjector, LinkError, RemoteController
    from .runs import closed_loop, finish, one_line

    faults = inject
    link = FaultInjector(transport, seed=seed, **faults) if faults else transport
    remote = RemoteController(pkg, link, timeout=timeout, pace=pace,
                              telemetry_every=telemetry_every,
                              trajectory=sc.trajectory if on_target else None)
    fw_log = ""
    try:
        try:
            info = remote.hello()
        except LinkError as exc:
            if mode == "hil" and "no answer" in str(exc) and budget:
                raise LinkError(
                    f"{exc} Nothing answered at {budget['baud']} baud: the board must run "
                    f"the firmware of {pkg.path} (make firmware ROBOT={pkg.name} ...), built "
                    f"for this rate (FW_BAUD, default "
                    f"{pkg.manifest['protocol'].get('default_baud', 115200)}), and be reset "
                    "after flashing") from None
            raise
        if configure:  # else the firmware booted from a compiled-in config
            remote.configure(sc.configs[controller])
        remote.link()
        log, wall = closed_loop(pkg, sc, remote, plant, duration,
                                f"{mode.upper()} {controller} {sc.name}", quiet)
        fw_stats = None
        if not log.interrupted:  # after a lost link there is nobody to ask
            try:
                fw_stats = remote.stats()
            except (RunnerError, KeyboardInterrupt) as exc:
                log.interrupted = f"no STATS after the run: {exc}"
                log.exit_code = 130 if isinstance(exc, KeyboardInterrupt) else 1
    finally:  # whatever happened: close the link, stop the firmware, no orphan process
        transport.close()
        if fw_stop:
            fw_log = fw_stop()
    budget = budget or _budget(pkg, sc.ts, int(pkg.manifest["protocol"].get("default_baud",
                                                                             115200)),
                               telemetry_every, on_target)
    extra = {"plant": plant_kind, "link": {"firmware": info, "runner_counts": dict(remote.counts),
                                    "budget": budget,
                                    "firmware_counts": fw_stats,
                                    "injected": dict(getattr(link, "injected", {})),
                                    "requested_faults": faults, **remote.latency_summary()}}
    if fw_log.strip():
        extra["link"]["firmware_log"] = fw_log.strip().splitlines()[-1]
    summary = finish(pkg, sc, log, wall, controller, mode, "float", out, force, extra, duration)
    click.echo(one_line(summary))
    lat = extra["link"].get("round_trip_us")
    if lat and fw_stats:
        click.echo(f"  round trip: mean {lat['mean']:.0f} us, p99 {lat['p99']:.0f} us; "
                   f"runner {dict(remote.counts) or 'no faults'}; firmware steps "
                   f"{fw_stats['steps']}, CRC errors {fw_stats['rx_crc_errors']}, duplicates "
                   f"{fw_stats['rx_duplicates']}, stale {fw_stats['rx_stale']}")
    click.echo(f"hil-run: wrote {out}/", err=True)
    return _exit_code(log, summary, fail_on_diverge)


@main.command(epilog=EXIT_CODES)
@common_options
@_inject_option
@_plant_option
@click.option("--watchdog-periods", type=click.IntRange(0, 65535), default=40,
              show_default=True, help="Firmware watchdog: periods without a valid "
              "measurement before the safe torque (0: off).")
@click.option("--boot-config", is_flag=True,
              help="Build the firmware with the scenario's config compiled in (as "
                   "export-config writes it) and send no CONFIG frame.")
@_guard
def pil(robot, controller, scenario, duration, out, force, quiet, fail_on_diverge, inject, seed,
        timeout, on_target_trajectory, telemetry_every, plant_kind, watchdog_periods,
        boot_config):
    """Processor in the loop: the host-built firmware on a pseudo-terminal, lock-step,
    with the real wire protocol. Results equal the float SIL run (same float controller,
    float32 on the wire)."""
    from . import hostfw
    from .api import make_plant
    from .link import FdTransport, LinkError

    pkg, sc, out = _setup(robot, scenario, controller, "pil", out, force)
    _check_on_target(sc, on_target_trajectory)
    faults = _parse_inject(inject)
    boot = _export_boot_config(pkg, sc, controller) if boot_config else None
    plant = make_plant(pkg, sc, plant_kind)
    fw = hostfw.start(pkg, sc.ts, watchdog_periods, boot_config=boot)
    try:
        code = _over_link(pkg, sc, controller, duration or sc.duration, out, force, quiet,
                          FdTransport(fw.fd), "pil", faults, seed, timeout, None, fw.stop,
                          plant, plant_kind, fail_on_diverge, configure=not boot_config,
                          telemetry_every=telemetry_every, on_target=on_target_trajectory)
    except LinkError as exc:
        _fail(exc, 1)
    sys.exit(code)


@main.command(epilog=EXIT_CODES)
@common_options
@_inject_option
@_plant_option
@click.option("--port", required=True, help="Serial device of the board, e.g. /dev/ttyACM0.")
@click.option("--baud", type=click.IntRange(min=300), default=None,
              help="Baud rate (default: the package's firmware default, the least standard "
                   "rate whose traffic fits the period). Refused up front when one period's "
                   "frames do not fit 80 % of Ts at this rate.")
@click.option("--no-pace", is_flag=True, help="Do not wait for real time between steps.")
@_guard
def hil(robot, controller, scenario, duration, out, force, quiet, fail_on_diverge, inject, seed,
        timeout, on_target_trajectory, telemetry_every, plant_kind, port, baud, no_pace):
    """Hardware in the loop: the board's firmware over a serial port, paced in real time.

    The runner is the plant; the board runs the controller. Errors name the fix: a
    missing port, no permission, no answer, a wrong protocol version or robot."""
    from .api import make_plant
    from .link import LinkError, SerialTransport

    pkg, sc, out = _setup(robot, scenario, controller, "hil", out, force)
    _check_on_target(sc, on_target_trajectory)
    faults = _parse_inject(inject)
    baud = baud or int(pkg.manifest["protocol"].get("default_baud", 115200))
    budget = _budget(pkg, sc.ts, baud, telemetry_every, on_target_trajectory)
    if not budget["fits"]:
        use = budget["least_standard_baud"]
        octets = budget["octets_per_period"]
        raise RunnerError(
            f"at {baud} baud one period's frames take {_ms(octets['to_firmware'], baud)} "
            f"to the board and {_ms(octets['from_firmware'], baud)} back, more than 80 % of "
            f"Ts = {sc.ts * 1e3:g} ms: " + (
                f"use --baud {use} and build the firmware with it (make firmware "
                f"ROBOT={pkg.name} BAUD={use} ...)" if use else
                "no standard rate is fast enough: raise Ts in the scenario"))
    plant = make_plant(pkg, sc, plant_kind)
    try:
        transport = SerialTransport(port, baud)
        code = _over_link(pkg, sc, controller, duration or sc.duration, out, force, quiet,
                          transport, "hil", faults, seed, timeout, None if no_pace else sc.ts,
                          None, plant, plant_kind, fail_on_diverge, budget=budget,
                          telemetry_every=telemetry_every, on_target=on_target_trajectory)
    except LinkError as exc:
        _fail(exc, 1 if "no answer" in str(exc) or "closed" in str(exc) else 2)
    sys.exit(code)


def _budget(pkg, ts: float, baud: int, telemetry_every: int = 1, on_target: bool = False
            ) -> dict:
    from contract.manifest import link_budget

    return link_budget(pkg.n, pkg.m, len(pkg.a_d_names), len(pkg.a_k_names), ts, baud,
                       telemetry_every, on_target)


def _ms(octets: int, baud: int) -> str:
    from contract.manifest import BITS_PER_OCTET

    return f"{octets * BITS_PER_OCTET / baud * 1e3:.2f} ms ({octets} octets)"


def _export_boot_config(pkg, sc, controller) -> Path:
    """The scenario's config as C in a build folder keyed by its content."""
    import hashlib

    from .config_export import config_sources

    files = config_sources(pkg, sc.configs[controller], sc.name, controller)
    key = hashlib.sha256("".join(files.values()).encode()).hexdigest()[:16]
    folder = Path("build") / f"boot-{pkg.name}-{key}"
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder / f"{pkg.name}_config.c"


@main.command("export-config")
@click.option("--robot", type=click.Path(file_okay=False, path_type=Path),
              default=Path("generated/planar3"), show_default=True,
              help="Generated package (made by codegen).")
@click.option("--scenario", default="paper", show_default=True,
              help="Scenario file, or the name of a shipped one.")
@click.option("--controller", type=CONTROLLER, default="rv", show_default=True)
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("."),
              show_default=True, help="Folder for <robot>_config.c and .h.")
@click.option("--force", is_flag=True, help="Replace config files written before.")
@_guard
def export_config(robot, scenario, controller, out, force):
    """Write the scenario's controller config as C (<robot>_config.c/.h): a const
    <robot>_ctrl_config_t with every gain commented with its unit. Build the firmware
    with it (make -C <package>/firmware host BOOT_CONFIG=<out>/<robot>_config.c) and it
    boots configured; a CONFIG frame still overrides it."""
    from .config_export import config_sources
    from .scenario import load_scenario, resolve_scenario

    pkg = load_package(robot)
    sc = load_scenario(resolve_scenario(scenario), pkg)
    if controller not in sc.configs:
        raise RunnerError(f"{sc.path} has no gains for {controller}: pick one of "
                          f"{', '.join(sc.configs)}")
    files = config_sources(pkg, sc.configs[controller], sc.name, controller)
    existing = [out / n for n in files if (out / n).exists()]
    if existing and not force:
        raise RunnerError(f"{', '.join(map(str, existing))} exist: pass --force to replace "
                          "them, or choose another --out")
    from contract.atomic import OutputError, write_file

    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            write_file(out / name, text)
    except OSError as exc:
        raise RunnerError(f"cannot write into {out}: {exc.strerror or exc}") from None
    except OutputError as exc:
        raise RunnerError(str(exc)) from None
    click.echo(f"hil-run: wrote {', '.join(str(out / n) for n in files)}", err=True)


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
    from .runs import one_line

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
        click.echo(one_line(s))
    if checked:
        click.echo("The paper's claims:")
        click.echo(claims.as_text(checked))
    click.echo(f"hil-run: wrote {out}/ (tables.md, claims.md, compare.json, figures)", err=True)


@main.command()
@click.option("--robot", type=click.Path(file_okay=False, path_type=Path),
              default=Path("generated/planar3"), show_default=True,
              help="Generated package (made by codegen).")
@click.option("--scenario", default="paper", show_default=True,
              help="Scenario file, or the name of a shipped one; its gains may be normalised "
                   "(gains: auto, K: {bandwidth: ...}, Gamma_d: {rate: ...}).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the scenario with every gain as plain numbers to this file (never "
                   "over an existing one).")
@_guard
def tune(robot, scenario, out):
    """Show the gains a scenario resolves to on this arm (normalised forms turned into
    matrices from the model, docs/controllers.md "Gains that carry over"), and with
    --out write the scenario with those numbers, to freeze or edit them."""
    import numpy as np

    from . import tuning
    from .scenario import load_scenario, resolve_scenario

    pkg = load_package(robot)
    path = resolve_scenario(scenario)
    sc = load_scenario(path, pkg)
    names = {"Gamma_d": pkg.a_d_names, "Gamma_k": pkg.a_k_names}
    for kind, cfg in sc.configs.items():
        click.echo(f"{kind.upper()} ({sc.name} on {pkg.name}):")
        for name in tuning.LAW_FIELDS.get(kind, ()):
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
        from contract.atomic import OutputError, write_file

        try:
            write_file(out, tuning.replace_gains(path.read_text(), tuning.gains_block(
                sc.configs)))
        except OutputError as exc:
            raise RunnerError(str(exc)) from None
        click.echo(f"hil-run: wrote {out} (the scenario with these gains as numbers)", err=True)


def _controllers(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in names if t not in KINDS]
    if not names or bad:
        raise RunnerError(f"--controller {text!r}: name one or more of {', '.join(KINDS)}, "
                          "separated by commas (e.g. rv,rvs)")
    return list(dict.fromkeys(names))


@main.command(epilog=EXIT_CODES)
@click.option("--robot", type=click.Path(file_okay=False, path_type=Path),
              default=Path("generated/planar3"), show_default=True,
              help="Generated package (made by codegen).")
@click.option("--controller", "controllers", default="rv,rvs", show_default=True,
              metavar="NAMES", help="Controllers to run on every sample, comma-separated "
              "(rv, rvs, baseline); each sees the same values.")
@click.option("--scenario", default="paper", show_default=True,
              help="Scenario file, or the name of a shipped one; the sweep varies its values.")
@click.option("--vary", "varies", multiple=True, metavar="KEY=RANGE",
              help="A value to vary (repeatable): KEY=LO:HI (uniform; a grid of --points), "
                   "KEY=LO:HI:log (log-uniform), KEY=V1,V2,... (these values). KEY: payload, "
                   "a_d_scale, a_k_scale, noise_q, noise_q_dot, noise_x, noise_x_dot, alpha, "
                   "beta, K_scale, Gamma_k_scale, Gamma_d_scale, W_scale (docs/sweeps.md).")
@click.option("--mode", type=click.Choice(["mc", "grid"]), default="mc", show_default=True,
              help="mc: --samples random draws; grid: every combination.")
@click.option("--samples", type=click.IntRange(1, 1_000_000), default=100, show_default=True,
              help="Monte Carlo samples (mc mode).")
@click.option("--points", type=click.IntRange(1, 1000), default=5, show_default=True,
              help="Grid values per LO:HI range (grid mode).")
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=0, show_default=True,
              help="Seed of the draws and of each run's sensor noise: the same seed gives "
                   "the same table.")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Seconds per run (default: the scenario's).")
@click.option("--tolerance", type=click.FloatRange(min=0, min_open=True), default=1e-3,
              show_default=True, help="A run converged: final position error below this (m) "
              "and no divergence.")
@click.option("--precision", type=click.Choice(["double", "float"]), default="double",
              show_default=True, help="Controller build: double (host) or float (C2000's).")
@click.option("--workers", type=click.IntRange(1, 1024), default=None,
              help="Local processes (default: one per core; 1 runs in this process).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run on a Dask distributed cluster (tcp://host:8786); its workers need "
                   "manipgen installed and the package folder at the same path.")
@click.option("--out", type=click.Path(path_type=Path), default=None,
              help="Sweep folder (default: runs/sweep-<scenario>).")
@click.option("--force", is_flag=True, help="Replace an earlier sweep in --out.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
@_guard
def sweep(robot, controllers, scenario, varies, mode, samples, points, seed, duration,
          tolerance, precision, workers, scheduler, out, force, quiet):
    """Robustness sweep: many SIL runs with the scenario's values varied, in local
    processes or on a Dask cluster. Writes runs.csv and runs.parquet (one row per run),
    sweep.json, tables.md (convergence rates) and figures (convergence.png, errors.png,
    stability.png). Interrupted, it writes the runs that finished."""
    import time

    from . import sweep as sw
    from . import sweep_report
    from .loop import Interrupted
    from .output import check_target, save_json, signals_deferred, write_run
    from .scenario import load_scenario, resolve_scenario

    names = _controllers(controllers)
    parsed = [sw.parse_vary(v) for v in varies]
    if scheduler is not None:
        sw.check_scheduler(scheduler)
    pkg = load_package(robot)
    sc_path = resolve_scenario(scenario).resolve()
    sc = load_scenario(sc_path, pkg)
    missing = [c for c in names if c not in sc.configs]
    if missing:
        raise RunnerError(f"{sc_path} has no gains for {', '.join(missing)}: add them, or "
                          f"pick from {', '.join(sc.configs)}")
    sw.check_keys(pkg, parsed, names)
    duration = duration or sc.duration
    out = out or Path("runs") / f"sweep-{sc.name}"
    check_target(out, force)
    samples_ = sw.plan(parsed, mode, samples, points, seed, names)
    build = (Path("build")).resolve()
    jobs = [sw.Job(sample=i, controller=c, values=tuple(v.items()), seed=s,
                   robot=str(pkg.path.resolve()), scenario=str(sc_path), precision=precision,
                   duration=duration, tolerance=tolerance, build_dir=str(build))
            for i, v, s in samples_ for c in names]
    # build the libraries once here, not once per worker at the same time
    sw.prepare(jobs[0])
    rows: list[dict] = []
    interrupted, code = "", 0
    t0 = time.perf_counter()
    workers = workers or sw.default_workers()
    where = f"Dask at {scheduler}" if scheduler else f"{workers} process(es)"
    click.echo(f"hil-run: {len(jobs)} runs ({len(samples_)} samples x {len(names)} "
               f"controllers, {duration:g} s each) on {where}", err=True)
    bar = contextlib.nullcontext() if quiet else click.progressbar(
        length=len(jobs), label="  sweep", file=sys.stderr, show_eta=True)

    def on_row(row: dict) -> None:
        rows.append(row)
        if not quiet:
            bar.update(1)

    try:
        with bar:
            sw.execute(jobs, workers, scheduler, on_row)
    except KeyboardInterrupt:
        interrupted, code = "interrupted by SIGINT (Ctrl-C)", 130
    except Interrupted as exc:
        interrupted, code = exc.reason, exc.exit_code
    except RunnerError:
        raise
    except Exception as exc:  # a worker died or the cluster went away: keep what finished
        interrupted, code = f"stopped by {type(exc).__name__}: {exc}", 1
    wall = time.perf_counter() - t0
    rows.sort(key=lambda r: (r["sample"], names.index(r["controller"])))
    keys = [v.key for v in parsed]
    cols = sw.columns(keys)
    meta = {"generator": "hil-run", "kind": "sweep", "name": out.name, "robot": pkg.name,
            "package": str(pkg.path), "scenario": sc.name, "scenario_file": str(sc_path),
            "controllers": names, "vary": [v.text() for v in parsed], "mode": mode,
            "samples": len(samples_), "points": points if mode == "grid" else None,
            "seed": seed, "duration": duration, "tolerance": tolerance,
            "precision": precision, "planned": len(jobs), "completed": len(rows),
            "interrupted": interrupted, "executor": where, "wall_time": wall,
            "runs_per_second": len(rows) / wall if wall else None,
            "rates": sweep_report.rates(rows, names), "columns": cols}

    def fill(tmp: Path) -> None:
        meta["files"] = sweep_report.write_table(tmp, rows, cols)
        meta["figures"] = sweep_report.figures(rows, parsed, names, tmp)
        (tmp / "tables.md").write_text(sweep_report.tables(meta))
        save_json(tmp / "sweep.json", meta)

    with signals_deferred():
        write_run(out, force, fill)
    for c, s in meta["rates"].items():
        rate = "-" if s["convergence_rate"] is None else f"{100 * s['convergence_rate']:.1f} %"
        click.echo(f"{c.upper()}: {s['converged']}/{s['runs']} converged ({rate}), "
                   f"{s['diverged']} diverged, {s['rejected']} rejected")
    done = f"{len(rows)}/{len(jobs)} runs in {wall:.1f} s"
    if interrupted:
        click.echo(f"hil-run: INTERRUPTED ({interrupted}) after {done}", err=True)
    click.echo(f"hil-run: {done}; wrote {out}/ ({', '.join(meta['files'])}, sweep.json, "
               "tables.md, figures)", err=True)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
