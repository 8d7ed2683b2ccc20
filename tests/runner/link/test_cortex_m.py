"""The firmware on an embedded processor: cross-compiled for an Arm Cortex-M4F
(arm-none-eabi-gcc, newlib, the package's linker script) and run under QEMU's mps2-an386
in closed loop with the real wire protocol (hil-run pil --target cortex-m4-qemu).

The float controller's arithmetic is IEEE single precision on both the host and the
M4F (no fused multiply-adds: -ffp-contract=off; cos/sin from the controller's own
routine, not either libm), so the emulated board's logs equal float SIL bit for bit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT, need_tool, ur5_pose_package

from hil_runner.cli import main
from hil_runner.link import qemu
from hil_runner.package import load_package

PLANAR3 = ROOT / "generated" / "planar3"
PUMA = ROOT / "generated" / "puma560"
PAPER = ROOT / "scenarios" / "paper.yaml"
PUMA_CIRCLE = ROOT / "scenarios" / "puma560-circle.yaml"
UR5_POSE = ROOT / "scenarios" / "ur5-pose.yaml"


@pytest.fixture(scope="module", autouse=True)
def toolchain():
    need_tool("arm-none-eabi-gcc", "the Cortex-M4F cross compiler (gcc-arm-none-eabi)")
    need_tool("qemu-system-arm", "the emulated Cortex-M4F board (qemu-system-arm)")


def _run(*args) -> tuple[int, str]:
    r = CliRunner().invoke(main, [*map(str, args), "-q"])
    return r.exit_code, r.output


def _same_as_float_sil(robot, scenario, law, duration, tmp_path, extra=(),
                       exact: bool = True, target: str = "cortex-m4-qemu") -> dict:
    """PIL on the emulated board and float SIL of the same run: their logs bit for bit
    (``exact``), else within POSE_BOUND; returns the board run's summary."""
    board, sil = tmp_path / f"{law}-{target}", tmp_path / f"{law}-sil"
    code, out = _run("pil", "--target", target, "--robot", robot, "--scenario",
                     scenario, "--controller", law, "--duration", duration, "--out", board,
                     *extra)
    assert code == 0, out
    code, out = _run("sil", "--precision", "float", "--robot", robot, "--scenario", scenario,
                     "--controller", law, "--duration", duration, "--out", sil)
    assert code == 0, out
    link = json.loads((board / "summary.json").read_text())["link"]
    with np.load(board / "log.npz") as a, np.load(sil / "log.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        assert np.array_equal(a["flags"], b["flags"]), (np.unique(a["flags"]), link)
        for key in b.files:
            if exact:
                assert np.array_equal(a[key], b[key]), (law, key, link)
            else:
                scale = max(1.0, float(np.abs(b[key]).max()))
                bound = POSE_BOUND.get(key, 0.0) * scale
                assert np.abs(a[key].astype(float) - b[key]).max() <= bound, (law, key)
    return json.loads((board / "summary.json").read_text())


# A pose task's float kernels take log R with sinf and atan2f, which newlib (the board)
# and glibc (the host) round differently in the last bit on some arguments: the runs then
# part at float rounding and stay together (measured over the UR5's 2 s: q 1.1e-8 rad,
# x 5.7e-9 m, tau 3.4e-5 N m of ~50, a_d_hat 7.6e-6); the bound is 30x that, relative to
# each signal's largest value (docs/target.md)
POSE_BOUND = {"t": 0.0, "x_d": 0.0, "flags": 0.0, "q": 3e-7, "q_dot": 6e-6, "x": 3e-7,
              "x_dot": 3e-6, "dx": 3e-7, "tau": 3e-5, "a_d_hat": 3e-5, "a_k_hat": 3e-6,
              "s": 1e-4}


def test_the_paper_runs_on_the_emulated_board_equal_float_sil(tmp_path):
    """RV over 5 s of the paper's run and RVS over 3 s on the Cortex-M4F equal float SIL
    bit for bit (the host firmware runs the whole 10 s in test_link.py); the run folder
    names the target, its image (sha256) and what it cost."""
    s = _same_as_float_sil(PLANAR3, PAPER, "rv", 5.0, tmp_path)
    _same_as_float_sil(PLANAR3, PAPER, "rvs", 3.0, tmp_path)
    t = s["target"]
    assert t["target"] == "cortex-m4-qemu" and t["machine"] == "mps2-an386"
    assert len(t["image_sha256"]) == 64 and t["memory"]["FLASH"]["used"] > 1000
    assert t["memory"]["RAM"]["size"] == 128 * 1024
    # a planar3 step takes thousands of instructions, never more than a period's worth
    assert 1000 < t["instructions_per_step_mean"] <= t["instructions_per_step_max"] < 1e6
    assert 0 < t["stack_used_octets"] < 16 * 1024
    assert t["steps"] == 1000


def test_the_cortex_m7_build_on_the_an500_equals_float_sil(tmp_path):
    """The same HAL and memory map, built for a Cortex-M7 (FPv5: its double-precision
    unit unused, the float code single precision as on the M4F) and run on QEMU's
    mps2-an500: RVS over 2 s of the paper's run equals float SIL bit for bit."""
    s = _same_as_float_sil(PLANAR3, PAPER, "rvs", 2.0, tmp_path, target="cortex-m7-qemu")
    t = s["target"]
    assert t["target"] == "cortex-m7-qemu" and t["machine"] == "mps2-an500"
    assert t["part_hz"] == 216_000_000 and t["instructions_per_step_mean"] > 1000
    out = subprocess.run(["arm-none-eabi-readelf", "-A", t["image"]], capture_output=True,
                         text=True, check=True).stdout
    assert "Tag_FP_arch: FPv5/FP-D16" in out, out  # the M4F's is VFPv4-D16


def test_the_stm32f405_hal_on_the_netduinoplus2_equals_float_sil(tmp_path):
    """An STM32F405's own HAL (USART1 on IRQ 37, TIM2, its memory map at 0x08000000)
    on QEMU's netduinoplus2: RVS over 2 s of the paper's run equals float SIL bit for
    bit; its step costs what the MPS2 image's does (the same code: within 2 %, so the
    emulated TIM2's rate the image assumes is right); the static stack bound is read
    from its vector table at 0x08000000."""
    s = _same_as_float_sil(PLANAR3, PAPER, "rvs", 2.0, tmp_path, target="stm32f405-qemu")
    t = s["target"]
    assert t["machine"] == "netduinoplus2" and t["part_hz"] == 168_000_000
    m4 = _same_as_float_sil(PLANAR3, PAPER, "rvs", 0.5, tmp_path / "m4")["target"]
    ratio = t["instructions_per_step_mean"] / m4["instructions_per_step_mean"]
    assert 0.98 < ratio < 1.02, ratio
    assert t["stack_used_octets"] <= t["stack_bound_octets"] < 4096
    out = subprocess.run(["arm-none-eabi-nm", t["image"]], capture_output=True, text=True,
                         check=True).stdout
    vectors = next(int(line.split()[0], 16) for line in out.splitlines()
                   if line.endswith(" vectors"))
    assert vectors == 0x08000000


def test_the_stm32f405_build_refuses_a_period_systick_cannot_count(tmp_path):
    """SysTick's reload has 24 bits: at 168 MHz a 100 ms period (16.8e6 counts) does
    not build, and the compiler names the check."""
    fw = PLANAR3 / "firmware"
    r = subprocess.run(["make", "--no-print-directory", "-C", str(fw), "stm32f405",
                        f"OUT={tmp_path}", "M4_DEFS=-DFW_TS_US=100000u"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "systick_reload_fits" in r.stdout + r.stderr
    ok = subprocess.run(["make", "--no-print-directory", "-C", str(fw), "stm32f405",
                         f"OUT={tmp_path / 'ok'}", "M4_DEFS=-DFW_TS_US=50000u"],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout + ok.stderr


def test_a_puma_560_at_1_khz_on_the_emulated_board_equals_float_sil(tmp_path):
    """...and its whole firmware's work a period is counted: more than the step by at
    least the octets it moved (each one through the UART, COBS and the CRC: ten
    instructions at the very least), less than the whole period of the emulated core,
    and its share of Ts on a 168 MHz part follows from the instruction count."""
    # lock-step: its frames need more than the firmware's 460800 baud on a board
    s = _same_as_float_sil(PUMA, PUMA_CIRCLE, "rvs", 0.4, tmp_path,
                           extra=("--allow-overrun",))
    t, link = s["target"], s["link"]
    assert t["instructions_per_step_mean"] > 5000
    octets = sum(link["budget"]["octets_per_period"].values())
    assert octets > 200
    assert t["instructions_per_period_mean"] > t["instructions_per_step_mean"] + 10 * octets
    assert t["instructions_per_period_mean"] <= t["instructions_per_period_max"]
    # one instruction a nanosecond under icount: a 1 ms period holds 1e6
    assert t["instructions_per_period_max"] < 1e6
    assert t["periods_measured"] == s["steps"] - 1
    share = t["instructions_per_period_mean"] / (168e6 * 1e-3)
    assert abs(t["share_of_period_mean"] - share) < 1e-12
    counts = link["firmware_counts"]
    assert counts["rx_lost"] == 0 and counts["overruns"] == 0


def test_the_ur5_pose_scenario_on_the_emulated_board(tmp_path, tmp_path_factory):
    """The UR5 from its URDF for 1 s: within POSE_BOUND of float SIL (its log R kernel
    calls each platform's sinf and atan2f), and not bit for bit. (POSE_BOUND was
    measured over 2 s; a second of it is what the test budget holds.)"""
    _same_as_float_sil(ur5_pose_package(tmp_path_factory), UR5_POSE, "rv", 1.0, tmp_path,
                       exact=False, extra=("--allow-overrun",))


def test_injected_faults_through_the_emulated_uart(tmp_path):
    """5 % of frames dropped and 5 % corrupted both ways: the retries and the duplicate
    cache carry the run to its end, and it converges as the clean run does."""
    out = tmp_path / "faults"
    code, text = _run("pil", "--target", "cortex-m4-qemu", "--robot", PLANAR3, "--scenario",
                      PAPER, "--controller", "rv", "--duration", 4, "--out", out,
                      "--inject", "drop=0.05,corrupt=0.05", "--seed", 7)
    assert code == 0, text
    s = json.loads((out / "summary.json").read_text())
    assert not s["interrupted"]["interrupted"] and not s["diverged"]["diverged"]
    assert s["steps"] == 800 and s["final_position_error"] < 1e-3
    injected = s["link"]["injected"]
    assert injected.get("tx_drop", 0) + injected.get("rx_drop", 0) > 10
    assert s["link"]["runner_counts"].get("retries", 0) > 10


def test_an_image_of_another_package_is_refused(tmp_path):
    """The firmware's HELLO carries its spec's hash: a scara4 image answering for
    planar3 is refused by the manifest, with the fix."""
    from hil_runner.link.remote import RemoteController
    from hil_runner.link.transports import LinkError

    image = qemu.build_image(load_package(ROOT / "generated" / "scara4"), 0.005,
                             build_dir=tmp_path)
    emulator = qemu.start(image)
    try:
        with pytest.raises(LinkError, match="scara4|spec|another"):
            RemoteController(load_package(PLANAR3), emulator.transport, timeout=0.5).hello()
    finally:
        emulator.stop()
    assert emulator.proc.poll() is not None


def test_a_silent_firmware_times_out_naming_the_target(tmp_path, monkeypatch):
    """An image that never answers (its UART disabled) ends in "no answer" naming the
    target, exit 1; QEMU is stopped."""
    bad = tmp_path / "silent"
    bad.mkdir()
    for f in PLANAR3.rglob("*"):
        if f.is_file() and "__pycache__" not in f.parts:
            dest = bad / f.relative_to(PLANAR3)
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(f.read_bytes())
    hal = bad / "firmware" / "hal_cortex_m.c"
    text = hal.read_text()
    assert text.count("UART_CTRL = 1u | 2u | 4u | 8u;") == 1  # else the image still talks
    hal.write_text(text.replace("UART_CTRL = 1u | 2u | 4u | 8u;", "UART_CTRL = 0u;"))
    code, out = _run("pil", "--target", "cortex-m4-qemu", "--robot", bad, "--scenario",
                     PAPER, "--timeout", 0.05, "--out", tmp_path / "run")
    assert code == 1, out
    assert "cortex-m4-qemu" in out and "no answer" in out
    assert not _qemu_children()


def test_qemu_dying_mid_run_saves_the_partial_run(tmp_path):
    """Kill the emulator once a tenth of the run is done (the run's own progress line on
    a pipe): the run stops as interrupted, exit 1, and what was simulated is written."""
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "hil_runner.cli", "pil", "--target",
                             "cortex-m4-qemu", "--robot", str(PLANAR3), "--scenario",
                             str(PAPER), "--duration", "30", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    said = []
    for line in proc.stderr:  # ready: the run says it has done a tenth of its 6000 steps
        said.append(line)
        if "10 % (" in line:
            break
    killed = _qemu_children(proc.pid)
    assert killed, "".join(said)
    for pid in killed:
        os.kill(pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 1, stdout + stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"]["interrupted"] and 600 <= s["steps"] < 6000, s["steps"]
    assert "closed the link" in s["interrupted"]["reason"]


def test_a_missing_emulator_names_the_debian_packages(tmp_path, monkeypatch):
    monkeypatch.setattr(qemu, "tools", lambda board=None: {"arm-none-eabi-gcc": None,
                                                "qemu-system-arm": None})
    code, out = _run("pil", "--target", "cortex-m4-qemu", "--robot", PLANAR3, "--out",
                     tmp_path / "x")
    assert code == 2 and "qemu-system-arm" in out and "gcc-arm-none-eabi" in out, out


def _qemu_children(parent: int | None = None) -> list[int]:
    """PIDs of qemu-system-arm processes (below ``parent``, or of this test process)."""
    parent = os.getpid() if parent is None else parent
    out = subprocess.run(["ps", "-eo", "pid,ppid,comm"], capture_output=True, text=True).stdout
    rows = [line.split() for line in out.splitlines()[1:]]
    kids, frontier = set(), {parent}
    while frontier:
        nxt = {int(p) for p, pp, *_ in rows if int(pp) in frontier}
        frontier = nxt - kids
        kids |= nxt
    return [int(p) for p, _, comm in rows if int(p) in kids and comm.startswith("qemu")]


def test_an_image_that_does_not_fit_fails_to_link_with_both_numbers(tmp_path):
    """A 200 KiB stack does not fit the board's 128 KiB of RAM: make fails, saying how
    much is used of how much, and by how many octets the region overflows."""
    res = subprocess.run(["make", "--no-print-directory", "-C", str(PLANAR3 / "firmware"),
                          "cortex-m4", f"OUT={tmp_path}",
                          "M4_DEFS=-Wl,--defsym=STACK_SIZE=200K"],
                         capture_output=True, text=True)
    out = res.stdout + res.stderr
    assert res.returncode != 0
    assert "region `RAM' overflowed by" in out and "128 KB" in out, out
    assert not (tmp_path / "cortex-m4" / "firmware.elf").exists()


def test_a_damaged_cached_image_is_built_again(tmp_path):
    """A truncated firmware.elf in the build cache was reused forever (the run failed
    21 s later with 'no answer to HELLO'); its sha256 beside it finds it, and the image
    is built again to the same bytes."""
    pkg = load_package(PLANAR3)
    first = qemu.build_image(pkg, 0.005, 0, None, tmp_path)
    first.elf.write_bytes(first.elf.read_bytes()[:1000])
    again = qemu.build_image(pkg, 0.005, 0, None, tmp_path)
    assert again.elf == first.elf and again.sha256 == first.sha256
    first.elf.write_bytes(os.urandom(4096))
    assert qemu.build_image(pkg, 0.005, 0, None, tmp_path).sha256 == first.sha256
    # the link's memory report deleted from the cache (a traceback before): built again
    (first.elf.parent / "size.txt").unlink()
    again = qemu.build_image(pkg, 0.005, 0, None, tmp_path)
    assert again.sha256 == first.sha256 and again.size == first.size


def test_an_image_whose_ram_overflows_says_what_uses_it(tmp_path):
    """A 59-parameter arm's image needed 268,744 B of 128 KB and the link error said
    only that: now it names the largest variables in RAM (from the linker's map) and
    what to change. Here planar3's linker script given 8 KiB of RAM."""
    import shutil

    from hil_runner.package import BuildFailure

    pkg_dir = tmp_path / "planar3"
    shutil.copytree(PLANAR3, pkg_dir, ignore=shutil.ignore_patterns("__pycache__", "build"))
    script = pkg_dir / "firmware" / "cortex_m4.ld"
    script.write_text(script.read_text().replace("LENGTH = 128K", "LENGTH = 8K"))
    with pytest.raises(BuildFailure) as err:
        qemu.build_image(load_package(pkg_dir), 0.005, 0, None, tmp_path / "b")
    msg = str(err.value)
    assert "region `RAM' overflowed" in msg and "the largest variables in RAM: " in msg, msg
    listed = msg.split("the largest variables in RAM: ", 1)[1].split(";", 1)[0]
    sizes = [int(part.rsplit(" ", 2)[1]) for part in listed.split(", ")]
    assert len(sizes) >= 3 and sizes == sorted(sizes, reverse=True) and sizes[0] > 500, listed
    assert "STACK_SIZE" in msg and "to fit:" in msg


def test_an_arm_with_no_uncertain_length_builds_and_runs(tmp_path):
    """An arm whose spec leaves every length known (a_k empty, as codegen's URDF reading
    gives without --uncertain) built with -Wextra -Werror: its firmware had loops
    'i < 0u' that never run, which -Wtype-limits refused (found by bench/new_arms.py on
    the UR10). Now it builds."""
    from click.testing import CliRunner

    from generator.cli import main as codegen

    spec = tmp_path / "known.yaml"
    spec.write_text("name: known\nconvention: planar\ngravity: [0, -9.81, 0]\nlinks:\n"
                    "  - {name: l1, joint: revolute, length: 0.3, mass: 1.0, inertia: rod}\n"
                    "  - {name: l2, joint: revolute, length: 0.25, mass: 0.8, inertia: rod}\n"
                    "task: [x, y]\n")
    out = tmp_path / "known"
    res = CliRunner().invoke(codegen, [str(spec), "--out", str(out)])
    assert res.exit_code == 0, res.output
    pkg = load_package(out)
    assert pkg.manifest["a_k"] == []
    image = qemu.build_image(pkg, 0.005, 0, None, tmp_path / "b")
    assert image.elf.is_file() and image.size["RAM"]["used"] > 0


def test_buffers_are_sized_by_the_largest_frame_of_a_period(tmp_path):
    """The firmware's buffers were sized for a CONFIG frame, whose p x p Gamma_d makes it
    the largest by far (24 KiB of the PUMA's RAM for the replies, a whole encoded CONFIG
    for the receiver). Read from the linked image's symbols: the transmit buffers (the
    reply's payload, frame, encoding and the two-reply cache) are the size of the
    largest frame the firmware sends; the receiver (one buffer, decoded in place) that
    of the largest it receives in a period, a MEASUREMENT, since a CONFIG comes in pieces
    no longer; no buffer of octets holds a whole config; each at one octet a byte
    (proto_octet_t is uint8_t where the part has one)."""
    need_tool("arm-none-eabi-nm", "the cross toolchain's nm (gcc-arm-none-eabi)")
    pkg = load_package(PUMA)
    proto = pkg.manifest["protocol"]
    sizes = proto["payload_octets"]
    sent = max(sizes[t] for t in ("HELLO", "COMMAND", "TELEMETRY", "ACK", "NACK", "STATS"))
    whole_config = 4 * proto["config_words"]
    assert whole_config > 10 * sent  # the point of the sizing
    received = max(sizes["MEASUREMENT"], sizes["LINK"], sizes["DEBUG"])
    assert sizes["CONFIG"] <= received == proto["max_payload"]

    def encoded(payload: int) -> int:
        frame = 6 + payload + 2
        return frame + frame // 254 + 2

    image = qemu.build_image(pkg, 0.001, 0, None, tmp_path)
    out = subprocess.run(["arm-none-eabi-nm", "-S", "--size-sort", str(image.elf)],
                         capture_output=True, text=True, check=True).stdout
    symbols = {}  # the variables in RAM (.bss, .data), by name
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "bBdD":
            symbols[parts[3]] = int(parts[1], 16)
    octet = 1  # proto_octet_t: uint8_t on a byte-addressed part (uint16_t on a C28x)
    assert symbols["payload"] == octet * sent
    assert symbols["tx_frame"] == octet * (6 + sent + 2)
    assert symbols["tx"] == octet * encoded(sent)
    assert symbols["cache"] == 2 * octet * encoded(sent)
    assert "frame" not in symbols
    # rx: its buffer, then its length and overflow flag (uint16_t each, 2-aligned)
    rx = octet * encoded(received)
    assert symbols["rx"] == rx + rx % 2 + 4
    big = [name for name in ("payload", "tx_frame", "tx", "cache", "rx", "rxr")
           if symbols[name] >= octet * whole_config]
    assert big == [], big


def _symbol_range(elf, name: str) -> tuple[int, int]:
    out = subprocess.run(["arm-none-eabi-nm", "-S", str(elf)], capture_output=True,
                         text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3] == name:
            start = int(parts[0], 16) & ~1
            return start, start + int(parts[1], 16)
    raise AssertionError(f"{name} not in {elf}")


@pytest.mark.parametrize("board", ["cortex-m4-qemu", "stm32f405-qemu"])
@pytest.mark.parametrize("what, kind, cfsr_bit", [
    (1, 5, 1 << 15),   # a read where nothing is mapped: BusFault, BFARVALID
    (2, 6, 1 << 16),   # an undefined instruction: UsageFault, UNDEFINSTR
    (3, 6, 1 << 25),   # a division by zero, trapped: UsageFault, DIVBYZERO
    (4, 256, 0),       # the stack guard overwritten: caught at the next tick
])
def test_a_fault_sends_zero_torque_resets_and_is_reported_in_hello(tmp_path, what, kind,
                                                                   cfsr_bit, board):
    """Built with the test hooks, the DEBUG message makes the firmware fault. The fault
    handler (or the stack guard) sends one COMMAND of zero torque with FAULT_CPU and a
    negative step time, resets the core, and the HELLO after the reset carries the
    record: the exception (IPSR's number), CFSR's bit for the cause, the faulting pc
    inside hal_test_fault (from the image's own symbols), the bad address for the bus
    fault. The runner's error names the fault; a cold boot has no record."""
    import struct

    from contract.firmware_targets import FIRMWARE_TARGETS
    from hil_runner.link import protocol as wire
    from hil_runner.link.remote import RemoteController

    pkg = load_package(PLANAR3)
    image = qemu.build_image(pkg, 0.005, 0, None, tmp_path, test_hooks=True,
                             board=FIRMWARE_TARGETS[board])
    cpu = next(f["bit"] for f in pkg.manifest["controller"]["faults"] if f["name"] == "CPU")
    emulator = qemu.start(image)
    try:
        remote = RemoteController(pkg, emulator.transport, timeout=0.5)
        assert remote.hello()["fault"] is None  # cold boot: RAM without a record
        remote._send(wire.TYPES["DEBUG"], struct.pack("<I", what))
        command = None
        deadline = time.monotonic() + 5
        while command is None and time.monotonic() < deadline:
            for f in remote._frames(0.2):
                if f.type == wire.TYPES["COMMAND"]:
                    command = f
        assert command is not None, "no COMMAND after the fault"
        n = pkg.n
        tau = struct.unpack_from(f"<{n}f", command.payload)
        flags, step_us = struct.unpack_from("<If", command.payload, 4 * n)
        assert tau == (0.0,) * n and flags & cpu and step_us < 0
        time.sleep(0.1)  # the reset
        record = remote.hello()["fault"]
    finally:
        emulator.stop()
    assert record["fault_count"] == 1 and record["fault_kind"] == kind
    if kind != 256:
        assert record["fault_cfsr"] & cfsr_bit
        lo, hi = _symbol_range(image.elf, "hal_test_fault")
        assert lo <= record["fault_pc"] < hi, (hex(record["fault_pc"]), hex(lo), hex(hi))
    if what == 1:
        assert record["fault_address"] == 0xA0000000


def test_the_runner_stops_on_a_fault_command_naming_it(tmp_path):
    """The fault's COMMAND arriving while the runner waits for an answer ends the
    request with the record read from the HELLO after the reset."""
    import struct

    from hil_runner.link import protocol as wire
    from hil_runner.link.remote import RemoteController
    from hil_runner.link.transports import LinkError

    pkg = load_package(PLANAR3)
    image = qemu.build_image(pkg, 0.005, 0, None, tmp_path, test_hooks=True)
    emulator = qemu.start(image)
    try:
        remote = RemoteController(pkg, emulator.transport, timeout=0.5)
        remote.hello()
        remote._send(wire.TYPES["DEBUG"], struct.pack("<I", 1))
        with pytest.raises(LinkError, match="processor fault.*BusFault at pc 0x.*"
                                            "address 0xa0000000"):
            remote.stats()
    finally:
        emulator.stop()
    assert remote.counts["fault_commands"] == 1


def test_images_without_the_test_hooks_refuse_debug(tmp_path):
    """The shipped image has no DEBUG message: it is an unknown type (NACK), no fault."""
    import struct

    from hil_runner.link import protocol as wire
    from hil_runner.link.remote import RemoteController
    from hil_runner.link.transports import LinkError

    pkg = load_package(PLANAR3)
    image = qemu.build_image(pkg, 0.005, 0, None, tmp_path)
    emulator = qemu.start(image)
    try:
        remote = RemoteController(pkg, emulator.transport, timeout=0.5)
        remote.hello()
        with pytest.raises(LinkError, match="refused DEBUG: unknown type"):
            remote._request(wire.TYPES["DEBUG"], struct.pack("<I", 1), {wire.TYPES["ACK"]},
                            "DEBUG")
        assert remote.hello()["fault"] is None
    finally:
        emulator.stop()
