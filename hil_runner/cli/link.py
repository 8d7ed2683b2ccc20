"""``hil-run pil`` and ``hil``: the controller's firmware behind the real wire protocol,
on a pseudo-terminal (the host build) or a serial port (the board)."""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import click

from contract.firmware_targets import FIRMWARE_TARGETS, HOST

from ..package import Package, RunnerError
from ..scenario import Circle
from ..scenario.definitions import computed_in_c
from .common import (
    EXIT_CODES,
    EXIT_OVERRUN,
    Number,
    RunArgs,
    exit_code,
    fail,
    gather,
    guard,
    plant_option,
    run_options,
    setup_run,
)

INJECT_KINDS = ("drop", "corrupt", "duplicate", "reorder", "garbage")


@dataclass
class LinkArgs:
    """The options shared by pil and hil: fault injection, retries, the link's load."""

    inject: str
    seed: int
    timeout: float | None
    telemetry_every: int
    on_target_trajectory: bool
    allow_overrun: bool
    plant_kind: str


def link_options(fn):
    """Options shared by pil and hil, as ``link: LinkArgs``."""
    return gather(
        LinkArgs, "link",
        click.option("--inject", default="", metavar="KIND=P,...",
                     help="Fault injection on the link, both ways: drop, corrupt, duplicate, "
                          "reorder, garbage (fractions of frames, each kind once), e.g. "
                          "drop=0.01,corrupt=0.01."),
        click.option("--seed", type=int, default=0, show_default=True,
                     help="Seed of the fault injection."),
        click.option("--timeout", type=Number(0.001, 3600.0), default=None,
                     help="The longest wait for an answer before a retry, s (default 0.05; "
                          "1 on an emulated board, whose first steps wait for QEMU to "
                          "translate the code)."),
        click.option("--telemetry-every", type=click.IntRange(1, 1_000_000), default=1,
                     show_default=True, help="The firmware sends TELEMETRY (the estimates) "
                     "every K-th period only; the log holds them in between."),
        click.option("--on-target-trajectory", is_flag=True,
                     help="The firmware computes the reference (the scenario's circle): "
                          "MEASUREMENT carries only t, q, q_dot, x, x_dot."),
        click.option("--allow-overrun", is_flag=True,
                     help="Run even where a period would not fit on a board: one period's "
                          "frames longer than 80 % of Ts at the baud rate (refused up front "
                          "otherwise), or the firmware's worst period longer than Ts on the "
                          f"part (otherwise exit {EXIT_OVERRUN}, the run written)."),
        plant_option,
    )(fn)


def parse_inject(text: str) -> dict[str, float]:
    """``--inject drop=0.01,corrupt=0.01``: each kind once, 0 <= P <= 0.5."""
    out: dict[str, float] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, _, value = item.partition("=")
        try:
            p = float(value)
        except ValueError:
            p = -1.0
        if key not in INJECT_KINDS or not 0.0 <= p <= 0.5:
            raise RunnerError(f"--inject {item!r}: expected KIND=P with KIND one of "
                              f"{', '.join(INJECT_KINDS)} and 0 <= P <= 0.5")
        if key in out:
            raise RunnerError(f"--inject: {key} given more than once")
        out[key] = p
    return out


def _check_on_target(sc, on_target: bool) -> None:
    """The firmware's on-target x_d is a circle with held coordinates: a turning tool
    (trajectory.spin) or another trajectory type is refused before anything starts."""
    if not on_target or computed_in_c(sc.trajectory):
        return
    if not isinstance(sc.trajectory, Circle):
        raise RunnerError(f"{sc.path}: --on-target-trajectory computes a circle on the "
                          "target, and this scenario's trajectory is not one: drop the "
                          "flag (the runner then sends x_d every period)")
    raise RunnerError(f"{sc.path}: --on-target-trajectory computes a circle with its "
                      "held coordinates on the target, and this scenario's "
                      "trajectory.spin turns the orientation too: drop the flag (the "
                      "runner then sends x_d every period) or the spin")


def _budget(pkg: Package, ts: float, baud: int, telemetry_every: int = 1,
            on_target: bool = False) -> dict:
    from contract.manifest import link_budget

    return link_budget(pkg.n, pkg.m, len(pkg.a_d_names), len(pkg.a_k_names), ts, baud,
                       telemetry_every, on_target)


def _refuse_unless_told(pkg: Package, ts: float, baud: int, link: LinkArgs,
                        mode: str) -> dict:
    """The link's budget at ``baud``; a period whose frames would not fit 80 % of Ts is
    refused (exit 2) unless --allow-overrun, then it is a warning after the run."""
    budget = _budget(pkg, ts, baud, link.telemetry_every, link.on_target_trajectory)
    if budget["fits"] or link.allow_overrun:
        return budget
    use = budget["least_standard_baud"]
    fix = (f"--baud {use}" + (f" with the firmware built for it (make firmware "
                              f"ROBOT={pkg.name} BAUD={use} ...)" if mode == "hil" else "")
           if use else "no standard rate is fast enough: raise Ts in the scenario")
    shrink = "" if link.telemetry_every > 1 and link.on_target_trajectory else \
        "; --telemetry-every K and --on-target-trajectory shrink the frames"
    raise RunnerError(
        f"{_too_slow(budget, ts)}: a board would not keep up ({fix}{shrink}; --allow-overrun "
        f"runs it anyway{', lock-step' if mode == 'pil' else ''})")


def _too_slow(budget: dict, ts: float) -> str:
    """What a link budget that does not fit says of its period's frames."""
    octets, baud = budget["octets_per_period"], budget["baud"]
    return (f"at {baud} baud one period's frames take {_ms(octets['to_firmware'], baud)} to "
            f"the firmware and {_ms(octets['from_firmware'], baud)} back, more than 80 % of "
            f"Ts = {ts * 1e3:g} ms")


def _over_the_part(target: dict) -> str:
    """What says the firmware's worst period would not fit Ts on the part ('' if none)."""
    cycles = target.get("cycles", {}).get("whole_firmware")
    if cycles and cycles["share_of_period_estimate_max"] > 1.0:
        return (f"by the cycle estimate its worst period takes "
                f"{100 * cycles['share_of_period_estimate_max']:.0f} % of Ts")
    if target.get("fits_part") is False:
        return (f"its worst period runs {target['instructions_per_period_max']:.0f} "
                "instructions, more than Ts holds")
    return ""


def _echo_target_cost(target: dict, ts: float) -> None:
    """The whole firmware's work a period on the emulated board, and a warning where it
    would not fit Ts on the part the board stands for."""
    if "instructions_per_period_mean" not in target:
        return
    mhz = target["part_hz"] / 1e6
    click.echo(f"  on the target: {target['instructions_per_period_mean']:.0f} instructions "
               f"a period for the whole firmware (worst "
               f"{target['instructions_per_period_max']:.0f}), the step "
               f"{target['instructions_per_step_mean']:.0f} of them; "
               f"{100 * target['share_of_period_mean']:.1f} % of Ts at {mhz:g} MHz "
               "(one cycle an instruction: a lower bound); stack "
               f"{target['stack_used_octets']} octets used, "
               + (f"{target['stack_bound_octets']} at most (static bound)"
                  if target.get("stack_bound_octets") else
                  f"no static bound ({target.get('stack_bound_unknown', 'not computed')})"))
    if not target["fits_part"]:
        click.echo(f"hil-run: warning: the firmware's worst period takes "
                   f"{target['instructions_per_period_max']:.0f} instructions, more than "
                   f"Ts = {ts * 1e3:g} ms holds at {mhz:g} MHz: on that part the steps "
                   "would be late (a longer ts, --telemetry-every K or "
                   "--on-target-trajectory lighten the period)", err=True)


CYCLES_TIMEOUT = 10.0  # s: under --cycles the board runs at the pace of its trace's reader


def _echo_cycles(cycles: dict | None, ts: float) -> None:
    """The cycle estimate from the instruction mix (``pil --cycles``)."""
    if cycles is None:
        return
    if "whole_firmware" not in cycles:
        click.echo(f"hil-run: warning: no cycle estimate: "
                   f"{cycles.get('error', 'the trace held no whole period')}", err=True)
        return
    whole, step, mhz = cycles["whole_firmware"], cycles["step"], cycles["part_hz"] / 1e6
    click.echo(f"  cycles at {mhz:g} MHz ({cycles['wait_states']} flash wait states, "
               f"{cycles['periods']} periods): whole firmware "
               f"{whole['cycles_estimate_mean']:.0f} a period (worst "
               f"{whole['cycles_estimate_max']:.0f}, bound {whole['cycles_bound_max']:.0f}) "
               f"= {100 * whole['share_of_period_estimate_mean']:.1f} % of Ts (worst "
               f"{100 * whole['share_of_period_estimate_max']:.1f} %, bound "
               f"{100 * whole['share_of_period_bound_max']:.1f} %), "
               f"{whole['cycles_per_instruction']:.2f} cycles an instruction; the step "
               f"{step['cycles_estimate_mean']:.0f}")
    if whole["share_of_period_estimate_max"] > 1.0:
        click.echo(f"hil-run: warning: by the cycle estimate the worst period takes "
                   f"{whole['cycles_estimate_max']:.0f} cycles, more than Ts = "
                   f"{ts * 1e3:g} ms holds at {mhz:g} MHz", err=True)


def _echo_board_time(ft: dict | None) -> None:
    """The board's own timing of its work a period (firmware_time)."""
    if not ft:
        return
    click.echo(f"  on the {'host' if ft['tick_hz'] == 1_000_000_000 else 'board'}: the "
               f"whole firmware {ft['period_us_mean']:.1f} us a period (worst "
               f"{ft['period_us_max']:.1f} us) = {100 * ft['share_of_period_mean']:.2f} % of "
               f"Ts, {ft['period_ticks_mean']:.0f} ticks at {ft['tick_hz'] / 1e6:g} MHz; "
               f"{ft['overruns']} overruns")


def _ms(octets: int, baud: int) -> str:
    from contract.manifest import BITS_PER_OCTET

    return f"{octets * BITS_PER_OCTET / baud * 1e3:.2f} ms ({octets} octets)"


@dataclass
class LinkRun:
    """One run over a link: what the command resolved, and how the link behaves."""

    controller: str
    mode: str  # pil | hil
    plant_kind: str
    faults: dict[str, float]
    seed: int
    timeout: float
    telemetry_every: int
    on_target: bool
    allow_overrun: bool = False
    pace: float | None = None  # s per step in real time (hil), None: lock-step
    configure: bool = True  # else the firmware booted from a compiled-in config
    budget: dict | None = None
    fw_stop: Callable[[], str] | None = None
    target: dict | None = None  # what the firmware ran on (an emulated board's image)
    cycles: Callable[[], dict | None] | None = None  # the cycle estimate, after fw_stop

    @classmethod
    def of(cls, run: RunArgs, link: LinkArgs, mode: str, emulated: bool = False,
           **more) -> LinkRun:
        timeout = link.timeout if link.timeout is not None else 1.0 if emulated else 0.05
        return cls(run.controller, mode, link.plant_kind, parse_inject(link.inject),
                   link.seed, timeout, link.telemetry_every, link.on_target_trajectory,
                   link.allow_overrun, **more)


def _hello(remote, pkg: Package, lr: LinkRun) -> dict:
    from ..link.remote import describe_fault
    from ..link.transports import LinkError

    try:
        info = remote.hello()
    except LinkError as exc:
        if lr.mode == "hil" and "no answer" in str(exc) and lr.budget:
            raise LinkError(
                f"{exc} Nothing answered at {lr.budget['baud']} baud: the board must run "
                f"the firmware of {pkg.path} (make firmware ROBOT={pkg.name} ...), built "
                f"for this rate (FW_BAUD, default {pkg.default_baud}), and be reset after "
                "flashing") from None
        raise
    if info.get("fault"):  # a board that reset after a fault, before this run
        click.echo(f"hil-run: warning: the firmware reports a processor fault before this "
                   f"run: {describe_fault(info['fault'])} (cleared by a power cycle)",
                   err=True)
    return info


def over_link(s, transport, lr: LinkRun, builds, run: RunArgs) -> int:
    """Shared by pil and hil: hello, config, the loop, counters from both ends. The plant
    is in ``builds`` before the firmware or the port is started, so nothing is compiled
    while the other end waits."""
    from .. import runs
    from ..link.faults import FaultInjector
    from ..link.remote import RemoteController
    from ..report.tables import one_line
    from .common import echo_run_warnings, progress_run

    pkg, sc = s.pkg, s.scenario
    link = FaultInjector(transport, seed=lr.seed, **lr.faults) if lr.faults else transport
    remote = RemoteController(pkg, link, timeout=lr.timeout, pace=lr.pace,
                              telemetry_every=lr.telemetry_every,
                              trajectory=sc.trajectory if lr.on_target else None)
    fw_log = ""
    try:
        info = _hello(remote, pkg, lr)
        if lr.configure:
            remote.configure(sc.configs[lr.controller])
        remote.link()
        steps = int(round(s.duration / sc.ts))
        ran = progress_run(f"{lr.mode.upper()} {lr.controller} {sc.name}", run.quiet, steps,
                           lambda progress: runs.run(pkg, sc, remote, s.duration,
                                                     loop="python", plant=lr.plant_kind,
                                                     builds=builds, progress=progress))
        log = ran.log
        fw_stats = None
        if not log.interrupted:  # after a lost link there is nobody to ask
            try:
                fw_stats = remote.stats()
            except (RunnerError, KeyboardInterrupt) as exc:
                log.interrupted = f"no STATS after the run: {exc}"
                log.exit_code = 130 if isinstance(exc, KeyboardInterrupt) else 1
    finally:  # whatever happened: close the link, stop the firmware, no orphan process
        transport.close()
        if lr.fw_stop:
            fw_log = lr.fw_stop()
    budget = lr.budget or _budget(pkg, sc.ts, pkg.default_baud, lr.telemetry_every,
                                  lr.on_target)
    extra = {**runs.plant_facts(builds, pkg, sc, lr.plant_kind), "link": {
        "firmware": info, "runner_counts": dict(remote.counts), "budget": budget,
        "firmware_counts": fw_stats, "injected": dict(getattr(link, "injected", {})),
        "requested_faults": lr.faults, **remote.latency_summary()}}
    if fw_log.strip():
        extra["link"]["firmware_log"] = fw_log.strip().splitlines()[-1]
    if lr.target is None:  # a board (or the host): its ticks are time, or cycles
        from ..link.remote import firmware_time

        extra["link"]["firmware_time"] = firmware_time(fw_stats, sc.ts)
    if lr.target is not None:
        from ..link import qemu

        board = FIRMWARE_TARGETS[lr.target["target"]]
        extra["target"] = {**lr.target, **qemu.profile(fw_stats, sc.ts, board)}
        cycles = lr.cycles() if lr.cycles is not None else None
        if cycles is not None:
            extra["target"]["cycles"] = cycles
    summary = runs.finish(pkg, sc, ran, runs.RunInfo(lr.controller, lr.mode, "float",
                                                     s.duration, extra,
                                                     run.figures == "png"), s.out, run.force)
    click.echo(one_line(summary))
    echo_run_warnings(summary, sc)
    lat = extra["link"].get("round_trip_us")
    if lat and fw_stats:
        click.echo(f"  round trip: mean {lat['mean']:.0f} us, p99 {lat['p99']:.0f} us; "
                   f"runner {dict(remote.counts) or 'no faults'}; firmware steps "
                   f"{fw_stats['steps']}, CRC errors {fw_stats['rx_crc_errors']}, duplicates "
                   f"{fw_stats['rx_duplicates']}, stale {fw_stats['rx_stale']}")
    _echo_target_cost(extra.get("target", {}), sc.ts)
    _echo_board_time(extra["link"].get("firmware_time"))
    _echo_cycles(extra.get("target", {}).get("cycles"), sc.ts)
    if not budget["fits"]:  # PIL's lock-step hides it: a board at this rate would lag
        use = budget["least_standard_baud"]
        click.echo(f"hil-run: warning: {_too_slow(budget, sc.ts)}: on a board the link "
                   "would not keep up ("
                   + (f"{use} baud would; " if use else "no standard rate would; ")
                   + "--telemetry-every K and --on-target-trajectory shrink the frames)",
                   err=True)
    click.echo(f"hil-run: wrote {s.out}/ ({runs.written(summary)})", err=True)
    code = exit_code(log, summary, run.fail_on_diverge)
    over = _over_the_part(extra.get("target", {}))
    overruns = (fw_stats or {}).get("overruns", 0) if lr.mode == "hil" else 0
    if overruns:
        over = over or f"the board counted {overruns} overruns (a period's work past Ts)"
    if code == 0 and over and not lr.allow_overrun:
        click.echo(f"hil-run: the firmware would not keep real time: {over} (the run is "
                   f"written; a longer ts, --telemetry-every K or --on-target-trajectory "
                   f"lighten the period; --allow-overrun accepts it)", err=True)
        return EXIT_OVERRUN
    return code


def export_boot_config(pkg: Package, sc, controller: str) -> Path:
    """The scenario's config as C in a build folder keyed by its content."""
    from ..link.config_export import config_sources

    files = config_sources(pkg, sc.configs[controller], sc.name, controller)
    key = hashlib.sha256("".join(files.values()).encode()).hexdigest()[:16]
    folder = Path("build") / f"boot-{pkg.name}-{key}"
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder / f"{pkg.name}_config.c"


@click.command(epilog=EXIT_CODES)
@run_options
@link_options
@click.option("--watchdog-periods", type=click.IntRange(0, 65535), default=None,
              help="Firmware watchdog: periods without a valid measurement before the safe "
              "torque (0: off; default 40 on the host, off on an emulated board, whose "
              "clock jumps ahead when a loaded host stalls QEMU).")
@click.option("--boot-config", is_flag=True,
              help="Build the firmware with the scenario's config compiled in (as "
                   "export-config writes it) and send no CONFIG frame.")
@click.option("--target", type=click.Choice(list(FIRMWARE_TARGETS)), default=HOST.name,
              show_default=True, help="; ".join(f"{t.name}: {t.doc}"
                                                for t in FIRMWARE_TARGETS.values()) + ".")
@click.option("--baud", type=click.IntRange(min=300), default=None,
              help="The baud rate a board would run the link at (default: the package's "
                   "firmware default): the period's frames are judged at it, and an "
                   "emulated board's image is built for it.")
@click.option("--cycles", is_flag=True,
              help="On a Cortex-M4 target: estimate the cycles of each period on the part "
                   "(168 MHz, flash wait states) from the instructions QEMU ran, priced by "
                   "the core's timings (docs/target.md; slower: keep --duration short).")
@guard
def pil(run: RunArgs, link: LinkArgs, watchdog_periods, boot_config, target, baud, cycles):
    """Processor in the loop: the host-built firmware on a pseudo-terminal, lock-step,
    with the real wire protocol. Results equal the float SIL run (same float controller,
    float32 on the wire).

    \b
    Examples:
      hil-run pil --scenario paper --controller rv
      hil-run pil --scenario paper --inject drop=0.01,corrupt=0.01
      hil-run pil --scenario paper --target cortex-m4-qemu
      hil-run pil --scenario paper --target cortex-m7-qemu
    """
    from ..link import hostfw
    from ..link.transports import FdTransport, LinkError
    from ..runs import Builds

    if cycles:  # refused before anything is built
        from ..link.qemu import require_cycle_model

        require_cycle_model(FIRMWARE_TARGETS[target])
    s = setup_run(run, "pil")
    _check_on_target(s.scenario, link.on_target_trajectory)
    budget = _refuse_unless_told(s.pkg, s.scenario.ts, baud or s.pkg.default_baud, link,
                                 "pil")
    if cycles and link.timeout is None:  # the trace's reader paces the board
        link.timeout = CYCLES_TIMEOUT
    lr = LinkRun.of(run, link, "pil", configure=not boot_config,
                    emulated=FIRMWARE_TARGETS[target].emulator is not None, budget=budget)
    if watchdog_periods is None:
        watchdog_periods = 40 if FIRMWARE_TARGETS[target].emulator is None else 0
    boot = export_boot_config(s.pkg, s.scenario, run.controller) if boot_config else None
    builds = Builds()
    builds.plant(s.pkg, s.scenario, link.plant_kind)
    if FIRMWARE_TARGETS[target].emulator is None:  # the firmware is a process here
        fw = hostfw.start(s.pkg, s.scenario.ts, watchdog_periods, boot_config=boot)
        transport, lr.fw_stop = FdTransport(fw.fd), fw.stop
    else:
        from ..link import qemu

        image = qemu.build_image(s.pkg, s.scenario.ts, watchdog_periods, boot,
                                 board=FIRMWARE_TARGETS[target], baud=baud)
        from ..bind.controller import controller_prefix

        step = f"{controller_prefix(s.pkg, 'float')}_ctrl_step"
        emulator = qemu.start(image, cycles=(step, s.scenario.ts) if cycles else None)
        transport, lr.fw_stop, lr.target = emulator.transport, emulator.stop, image.summary()
        lr.cycles = lambda: emulator.cycles
    try:
        code = over_link(s, transport, lr, builds, run)
    except LinkError as exc:
        fail(exc if lr.target is None else f"{exc} (target {target}: the image "
             f"{lr.target['image']} on QEMU's {lr.target['machine']})", 1)
    sys.exit(code)


@click.command(epilog=EXIT_CODES)
@run_options
@link_options
@click.option("--port", required=True, help="Serial device of the board, e.g. /dev/ttyACM0.")
@click.option("--baud", type=click.IntRange(min=300), default=None,
              help="Baud rate (default: the package's firmware default, the least standard "
                   "rate whose traffic fits the period). Refused up front when one period's "
                   "frames do not fit 80 % of Ts at this rate.")
@click.option("--no-pace", is_flag=True, help="Do not wait for real time between steps.")
@guard
def hil(run: RunArgs, link: LinkArgs, port, baud, no_pace):
    """Hardware in the loop: the board's firmware over a serial port, paced in real time.

    The runner is the plant; the board runs the controller. Errors name the fix: a
    missing port, no permission, no answer, a wrong protocol version or robot.

    \b
    Example:
      hil-run hil --scenario paper --port /dev/ttyUSB0 --baud 921600
    """
    from ..link.transports import LinkError, SerialTransport
    from ..runs import Builds

    s = setup_run(run, "hil")
    pkg, sc = s.pkg, s.scenario
    _check_on_target(sc, link.on_target_trajectory)
    baud = baud or pkg.default_baud
    budget = _refuse_unless_told(pkg, sc.ts, baud, link, "hil")
    lr = LinkRun.of(run, link, "hil", pace=None if no_pace else sc.ts, budget=budget)
    builds = Builds()
    builds.plant(pkg, sc, link.plant_kind)
    try:
        code = over_link(s, SerialTransport(port, baud), lr, builds, run)
    except LinkError as exc:
        fail(exc, 1 if "no answer" in str(exc) or "closed" in str(exc) else 2)
    sys.exit(code)
