"""The firmware cross-compiled for an Arm Cortex-M and run under QEMU: the embedded
targets of ``hil-run pil --target cortex-m4-qemu`` (``-M mps2-an386``) and
``cortex-m7-qemu`` (``-M mps2-an500``), records in contract/firmware_targets.py.

The image is the package's own firmware/Makefile target (``cortex-m4``, arm-none-eabi-gcc,
newlib, the package's linker script), built once per period, watchdog and boot config
into a build folder keyed by its inputs. QEMU runs it with ``-icount shift=0``: virtual
time advances one nanosecond per instruction, so the firmware's timer (SysTick at the
board's 25 MHz) measures each control step in instructions, the same on every host. The
board's UART0 is a Unix socket QEMU listens on; the runner connects before the guest
starts, so no octet is lost. The emulator is stopped when the run ends, fails or is
interrupted: no orphan process.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import select
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from contract.firmware_targets import CORTEX_M4_QEMU, FirmwareTarget
from contract.native import intact, seal

from ..children import parent_watch, temp_folder
from ..package import BuildFailure, Package, RunnerError
from . import stack_bound
from .remote import counter64
from .transports import LinkError

# the default board: make target, HAL, emulator, machine, clock (each call may name another)
BOARD = CORTEX_M4_QEMU
ICOUNT_SHIFT = 0  # 2^0 ns of virtual time per instruction


def instructions_per_tick(tick_hz: float) -> float:
    """Instructions a tick of a timer at ``tick_hz`` counts under icount (a nanosecond
    of virtual time is 2^ICOUNT_SHIFT instructions): 40 at the MPS2's 25 MHz."""
    return 1e9 / 2**ICOUNT_SHIFT / tick_hz


START_TIMEOUT = 20.0  # s for QEMU to open its socket
READER_TIMEOUT = 120.0  # s for the trace's reader to sum up after QEMU ends


def tools(board: FirmwareTarget = BOARD) -> dict[str, str | None]:
    """Where the cross compiler and the emulator are (None: not installed)."""
    return {"arm-none-eabi-gcc": shutil.which("arm-none-eabi-gcc"),
            board.emulator: shutil.which(board.emulator)}


def _need(tool: str, board: FirmwareTarget) -> str:
    path = tools(board)[tool]
    if path is None:
        raise RunnerError(f"--target {board.name} needs {tool}, which is not installed: "
                          f"install the Debian packages {' '.join(board.debian)} (`make "
                          "toolchains` does, as root or with sudo)")
    return path


@dataclass
class Image:
    """A built firmware image and what the run folder says of it."""

    elf: Path
    sha256: str
    size: dict[str, dict[str, int]]  # region: {"used", "size"} octets (the link's report)
    board: FirmwareTarget = BOARD
    stack: dict = field(default_factory=dict)  # stack_bound.StackBound.summary()

    def summary(self) -> dict:
        return {"target": self.board.name, "machine": self.board.machine,
                "image": str(self.elf), "image_sha256": self.sha256, "memory": self.size,
                "instructions_per_tick": instructions_per_tick(self.board.tick_hz),
                **self.stack}


_UNITS = {"B": 1, "KB": 1024, "MB": 1024**2, "GB": 1024**3}


def parse_memory_usage(text: str) -> dict[str, dict[str, int]]:
    """ld --print-memory-usage's table: {region: {"used": octets, "size": octets}}."""
    out = {}
    for m in re.finditer(r"^\s*(\w+):\s+(\d+)\s*(B|KB|MB|GB)\s+(\d+)\s*(B|KB|MB|GB)", text,
                         re.MULTILINE):
        out[m.group(1)] = {"used": int(m.group(2)) * _UNITS[m.group(3)],
                           "size": int(m.group(4)) * _UNITS[m.group(5)]}
    return out


_SECTION = re.compile(r"^ \.(bss|data)\.(\S+)\s*\n?\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s",
                      re.MULTILINE)


def ram_users(map_text: str, most: int = 6) -> list[tuple[str, int]]:
    """The largest variables in RAM by the linker's map (each in its own .bss/.data
    section: the firmware is built with -fdata-sections), largest first."""
    sizes: dict[str, int] = {}
    for m in _SECTION.finditer(map_text):
        name = m.group(2).split(".")[0]
        sizes[name] = sizes.get(name, 0) + int(m.group(3), 16)
    return sorted(sizes.items(), key=lambda kv: -kv[1])[:most]


def ram_hint(said: str, map_file: Path, board: FirmwareTarget = BOARD) -> str:
    """For a link whose RAM overflowed: what uses the RAM and what to change."""
    if "region `RAM' overflowed" not in said:
        return ""
    try:
        users = ram_users(map_file.read_text(errors="replace"))
    except OSError:
        users = []
    listed = ", ".join(f"{name} {size} B" for name, size in users) or "(no map written)"
    return (f"\nthe largest variables in RAM: {listed}; and the stack (STACK_SIZE in "
            f"{board.linker_script}). The protocol's buffers hold a period's largest "
            "frame (a CONFIG comes in pieces); the controller and its config (ctrl, cfg) "
            "grow with the base parameters (Gamma_d is p x p); to fit: a board with more "
            "RAM (its linker script), a smaller stack (-Wl,--defsym=STACK_SIZE=...), or "
            "fewer base parameters (fewer friction terms, fewer uncertain lengths)")


def build_image(pkg: Package, ts: float, watchdog_periods: int = 40,
                boot_config: Path | None = None, build_dir: Path | None = None,
                test_hooks: bool = False, board: FirmwareTarget = BOARD,
                baud: int | None = None) -> Image:
    """The package's image for ``board`` and period ``ts``, built by its firmware
    Makefile (``test_hooks``: with the DEBUG message that injects faults, tests only)."""
    _need("arm-none-eabi-gcc", board)
    fw = pkg.path / "firmware"
    if not (fw / board.hal).is_file() or not (fw / board.linker_script).is_file():
        raise RunnerError(f"{pkg.path} has no firmware/{board.hal} or {board.linker_script} "
                          "(deleted?): regenerate it with codegen")
    ts_us = int(round(ts * 1e6))
    if abs(ts_us - ts * 1e6) > 1e-6 or ts_us < 1:
        raise RunnerError(f"--target {board.name} runs whole microseconds of period: Ts = {ts:g} s "
                          "is not")
    defs = f"-DFW_TS_US={ts_us}u -DFW_WATCHDOG_PERIODS={watchdog_periods}u"
    if test_hooks:
        defs += " -DFW_TEST_HOOKS=1"
    if baud is not None:  # the UART's rate on a board (the emulator's does not wait)
        defs += f" -DFW_BAUD={baud}u"
    if board.emulator_defs:
        defs += " " + " ".join(board.emulator_defs)
    digest = hashlib.sha256(defs.encode())
    sources = sorted(fw.glob("*")) + [pkg.path / "controller_float.c",
                                      pkg.path / "controller_float.h",
                                      pkg.path / "kernels_float.c", pkg.path / "kernels_float.h"]
    for p in sources + ([boot_config] if boot_config else []):
        if p.is_file():
            digest.update(p.name.encode() + p.read_bytes())
    out = (Path(build_dir or "build") /
           f"{pkg.name}_{board.make_target}_{digest.hexdigest()[:16]}").resolve()
    elf = out / board.image
    size_file = elf.parent / "size.txt"  # the link's memory report, written beside it
    if not intact(elf) or not size_file.is_file():
        # never built, damaged since (its sha256 differs) or its report gone: build it
        elf.unlink(missing_ok=True)  # make would take a damaged newer file for done
        args = ["make", "--no-print-directory", "-C", str(fw), board.make_target, f"OUT={out}",
                f"M4_DEFS={defs}"]
        if boot_config is not None:
            args.append(f"BOOT_CONFIG={Path(boot_config).resolve()}")
        res = subprocess.run(args, capture_output=True, text=True)
        if res.returncode != 0 or not elf.is_file():
            said = (res.stdout + res.stderr).strip()
            raise BuildFailure(f"building the {board.name} image failed:\n{said[-3000:]}"
                               + ram_hint(said, elf.with_suffix(".map"), board))
        seal(elf, elf)
    try:
        size = parse_memory_usage(size_file.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise BuildFailure(f"the {board.name} image was built but its memory report "
                           f"{size_file} cannot be read ({exc}): delete {out} and run "
                           "again") from exc
    found = stack_bound.bound(elf)
    return Image(elf, hashlib.sha256(elf.read_bytes()).hexdigest(), size, board,
                 found.summary() if found else {})


class SocketTransport:
    """The emulated board's UART as a Unix socket (reads with a timeout; the emulator
    closing it is a lost link, as a dead host firmware's pty is)."""

    def __init__(self, sock: socket.socket):
        self.sock = sock
        sock.setblocking(False)

    def write(self, data: bytes) -> None:
        try:
            self._send(data)
        except OSError as exc:
            raise LinkError(f"the emulated board closed the link ({exc})") from exc

    def _send(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            _, ready, _ = select.select([], [self.sock], [], 5.0)
            if not ready:
                raise LinkError("the emulated board does not take octets (QEMU stopped?)")
            view = view[self.sock.send(view):]

    def read(self, timeout: float) -> bytes:
        ready, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        if not ready:
            return b""
        try:
            data = self.sock.recv(65536)
        except BlockingIOError:
            return b""
        except OSError as exc:
            raise LinkError(f"the emulated board closed the link ({exc})") from exc
        if not data:
            raise LinkError("the emulated board closed the link (QEMU exited)")
        return data

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()


@dataclass
class Emulator:
    """A running QEMU and our end of its board's UART."""

    proc: subprocess.Popen
    transport: SocketTransport
    folder: tempfile.TemporaryDirectory = field(repr=False)
    reader: subprocess.Popen | None = None  # the trace's reader (start(cycles=...))
    cycles: dict | None = None  # its summary, after stop(); {"error": ...} if it failed

    def stop(self) -> str:
        """Close the link, end QEMU (terminate, then kill), return what it printed."""
        self.transport.close()
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            _, err = self.proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        if self.reader is not None:  # QEMU closed the FIFO: the reader sums up and ends
            self.cycles = _reader_result(self.reader)
        self.folder.cleanup()
        return err or ""


def _reader_result(reader: subprocess.Popen) -> dict:
    try:
        out, err = reader.communicate(timeout=READER_TIMEOUT)
    except subprocess.TimeoutExpired:
        reader.kill()
        reader.communicate()
        return {"error": f"the trace's reader did not finish within {READER_TIMEOUT:g} s"}
    if reader.returncode != 0:
        return {"error": f"the trace's reader failed: {(err or '').strip()[-400:]}"}
    try:
        return json.loads(out)
    except ValueError:
        return {"error": "the trace's reader wrote no summary"}


def start_reader(fifo: str, image: Image, step_symbol: str, ts: float) -> subprocess.Popen:
    """``python -m hil_runner.link.cycles`` reading QEMU's trace from ``fifo`` as it is
    written (a run's trace would fill a disk: about 0.6 MB a period for a 6-axis arm)."""
    os.mkfifo(fifo)
    return subprocess.Popen([sys.executable, "-m", "hil_runner.link.cycles", fifo,
                             str(image.elf), step_symbol, repr(ts),
                             repr(float(image.board.part_hz))],
                            preexec_fn=parent_watch(), stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def require_cycle_model(board: FirmwareTarget) -> None:
    """Refuse --cycles on a target hil_runner/link/cycles.py has no model for."""
    if not board.cycle_model:
        from contract.firmware_targets import FIRMWARE_TARGETS

        raise RunnerError("--cycles needs a target with a cycle model ("
                          + ", ".join(t.name for t in FIRMWARE_TARGETS.values()
                                      if t.cycle_model) + f"), not {board.name}")


def start(image: Image, icount: bool = True,
          cycles: tuple[str, float] | None = None) -> Emulator:
    """QEMU running ``image``, its UART0 connected to us before the guest starts. With
    ``cycles = (step symbol, Ts)`` QEMU also writes each block it translates and runs
    into a FIFO that hil_runner/link/cycles.py reads: the instruction mix, priced in
    cycles (``Emulator.cycles`` after stop())."""
    board = image.board
    qemu = _need(board.emulator, board)
    if cycles is not None:
        require_cycle_model(board)
    folder = temp_folder("manipgen-qemu-")  # and a killed run's folders removed
    path = os.path.join(folder.name, "uart0")
    args = [qemu, "-M", board.machine, "-nographic", "-monitor", "none", "-nodefaults",
            "-chardev", f"socket,id=uart0,path={path},server=on,wait=on",
            "-serial", "chardev:uart0", "-kernel", str(image.elf)]
    if icount:
        args += ["-icount", f"shift={ICOUNT_SHIFT},align=off,sleep=on"]
    reader = None
    if cycles is not None:  # nochain: every block's execution passes the logger
        fifo = os.path.join(folder.name, "trace")
        reader = start_reader(fifo, image, *cycles)
        args += ["-d", "in_asm,exec,nochain", "-D", fifo]
    try:
        proc = subprocess.Popen(args, preexec_fn=parent_watch(), stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True)
    except OSError as exc:
        if reader is not None:
            reader.kill()
            reader.communicate()
        folder.cleanup()
        raise RunnerError(f"cannot start {qemu}: {exc}") from exc
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    deadline = time.monotonic() + START_TIMEOUT
    while True:
        try:
            sock.connect(path)
            break
        except (FileNotFoundError, ConnectionRefusedError):
            if proc.poll() is not None or time.monotonic() > deadline:
                sock.close()
                err = proc.communicate()[1] if proc.poll() is not None else ""
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
                if reader is not None:  # it may wait for a FIFO nobody opened
                    reader.kill()
                    reader.communicate()
                folder.cleanup()
                raise RunnerError(f"QEMU ({board.machine}) did not start: "
                                  f"{(err or 'no socket after 20 s').strip()[-800:]}") from None
            time.sleep(0.02)
    return Emulator(proc, SocketTransport(sock), folder, reader)


def profile(fw_stats: dict | None, ts: float, board: FirmwareTarget = BOARD) -> dict:
    """The firmware's cost on the emulated board, from its STATS: instructions per
    control step and per period of the whole firmware (mean and worst), their share of
    Ts on the part the board stands for (board.part_hz, one cycle an instruction: a lower
    bound), and the stack's high-water mark. Under icount a nanosecond of virtual time is
    2^ICOUNT_SHIFT instructions, so a tick of the firmware's timer (tick_hz, which it
    reports) is 1e9 / 2^ICOUNT_SHIFT / tick_hz instructions."""
    if not fw_stats or not fw_stats.get("steps") or "step_ticks_max" not in fw_stats:
        return {}
    steps, tick_hz = fw_stats["steps"], fw_stats["tick_hz"]
    per_tick = instructions_per_tick(tick_hz or board.tick_hz)
    total = counter64(fw_stats, "step_ticks_sum")
    out = {"steps": steps, "tick_hz": tick_hz, "instructions_per_tick": per_tick,
           "instructions_per_step_mean": total / steps * per_tick,
           "instructions_per_step_max": fw_stats["step_ticks_max"] * per_tick,
           "stack_used_octets": fw_stats["stack_used"],
           "rx_lost_octets": fw_stats.get("rx_lost", 0)}
    periods = fw_stats.get("periods", 0)
    if periods:
        whole = counter64(fw_stats, "period_ticks_sum")
        mean, worst = whole / periods * per_tick, fw_stats["period_ticks_max"] * per_tick
        cycles = board.part_hz * ts
        out.update({"periods_measured": periods,
                    "instructions_per_period_mean": mean,
                    "instructions_per_period_max": worst,
                    "part_hz": board.part_hz,
                    "share_of_period_mean": mean / cycles,
                    "share_of_period_max": worst / cycles,
                    "fits_part": worst <= cycles})
    return out
