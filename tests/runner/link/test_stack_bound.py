"""The static stack bound read from a linked Cortex-M image (hil_runner/link/stack_bound.py):
frames against GCC's own -fstack-usage, a hand-written image whose bound is known by
construction, what makes a bound unknown, and the bound above the measured high-water
mark on the emulated board."""

from __future__ import annotations

import subprocess

import pytest
from conftest import ROOT, need_tool

from hil_runner.link import qemu
from hil_runner.link import stack_bound as sb
from hil_runner.package import load_package

LD = "SECTIONS { .text 0 : { KEEP(*(.isr_vector)) *(.text*) *(.rodata*) } " \
     ".data 0x20000000 : { *(.data*) *(.bss*) } }\n"


@pytest.fixture(scope="module", autouse=True)
def toolchain():
    need_tool("arm-none-eabi-gcc", "the Cortex-M cross compiler (gcc-arm-none-eabi)")


def _link(tmp_path, source: str, suffix: str) -> object:
    src = tmp_path / f"prog{suffix}"
    src.write_text(source)
    (tmp_path / "t.ld").write_text(LD)
    elf = tmp_path / "prog.elf"
    subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                    "-mfloat-abi=hard", "-O1", "-nostdlib", "-nostartfiles", "-T",
                    str(tmp_path / "t.ld"), "-o", str(elf), str(src)], check=True)
    return elf


ASM = """
  .syntax unified
  .thumb
  .section .isr_vector, "a"
  .word 0x20001000, Reset_Handler + 1, 0, 0
  .rept 12
  .word 0
  .endr
  .word Irq_Handler + 1
  .text
  .thumb_func
Reset_Handler:
  push {r4, lr}
  sub sp, #8
  bl f
  b Reset_Handler
  .thumb_func
f:
  push {r4, r5, r6, r7, lr}
  vpush {d8-d9}
  bl g
  vpop {d8-d9}
  pop {r4, r5, r6, r7, pc}
  .thumb_func
g:
  sub sp, #100
  add sp, #100
  bx lr
  .thumb_func
Irq_Handler:
  push {lr}
  bl g
  pop {pc}
"""


def test_a_hand_written_image_has_the_bound_it_was_built_with(tmp_path):
    """Reset_Handler 8 + 8, f 20 + 16, g 100: the background's 152 octets; the IRQ's
    handler 4 + g's 100 + the FP exception frame (26 words and an alignment word);
    no HardFault or NMI handler."""
    b = sb.bound(_link(tmp_path, ASM, ".s"))
    assert b.unknown == ""
    assert b.paths["background"] == (152, ["Reset_Handler", "f", "g"])
    assert b.paths["priority 0 handler"] == (4 + 100 + 108, ["Irq_Handler", "g"])
    assert b.octets == 152 + 212


@pytest.mark.parametrize("body, why", [
    ("volatile int a[sink + 1]; a[0] = 1; sink = a[0];", "sp lowered by a register"),
    ("table[sink]();", "indirect call"),
    ("sink = rec(sink);", "recursion through rec"),
])
def test_what_has_no_bound_says_why(tmp_path, body, why):
    """A variable-length array, a call through a pointer, recursion: no bound, and the
    reason names the function."""
    source = ("typedef void (*fn)(void);\nvolatile int sink;\n"
              "static void leaf(void) { sink = 1; }\nfn table[1] = {leaf};\n"
              "int rec(int n) { return n ? rec(n - 1) + sink : 0; }\n"
              f"void Reset_Handler(void) {{ {body} for (;;) {{}} }}\n"
              "__attribute__((section(\".isr_vector\"), used)) static const fn "
              "vectors[2] = {(fn)0x20001000, Reset_Handler};\n")
    b = sb.bound(_link(tmp_path, source, ".c"))
    assert b.octets is None and why in b.unknown, b.unknown
    assert b.summary()["stack_bound_unknown"] == b.unknown


def test_frames_equal_gccs_stack_usage_on_the_firmware(tmp_path):
    """Every function GCC compiled for the PUMA's M4F image: the frame read from the
    disassembly equals the one -fstack-usage reports (static), and none is dynamic."""
    fw = ROOT / "generated" / "puma560" / "firmware"
    out = tmp_path / "b"
    subprocess.run(["make", "--no-print-directory", "-C", str(fw), "cortex-m4", f"OUT={out}",
                    "M4_DEFS=-DFW_TS_US=1000u -fstack-usage"], check=True,
                   capture_output=True)
    elf = out / "cortex-m4" / "firmware.elf"
    funcs = sb.parse(subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn",
                                     str(elf)], capture_output=True, text=True,
                                    check=True).stdout)
    compared = 0
    for su in (out / "cortex-m4").glob("*.su"):
        for line in su.read_text().splitlines():
            where, octets, kind = line.split("\t")
            name = where.rsplit(":", 1)[-1]
            assert kind == "static", line
            if name in funcs:  # inlined or removed by --gc-sections otherwise
                assert funcs[name].frame == int(octets), (name, funcs[name].frame, octets)
                compared += 1
    assert compared > 40


def test_the_bound_is_above_what_a_run_used(tmp_path):
    """On the emulated board the painted stack's high-water mark after a PUMA run is
    below the image's bound, and the bound below the 16 KiB the linker script keeps."""
    need_tool("qemu-system-arm", "the emulated board (qemu-system-arm)")
    from click.testing import CliRunner

    from hil_runner.cli import main

    pkg = load_package(ROOT / "generated" / "puma560")
    image = qemu.build_image(pkg, 0.001, 0, None, tmp_path / "b")
    bound = image.stack["stack_bound_octets"]
    assert 500 < bound < 16 * 1024
    out = tmp_path / "run"
    r = CliRunner().invoke(main, ["pil", "--target", "cortex-m4-qemu", "--robot",
                                  str(pkg.path), "--scenario", "puma560-circle",
                                  "--duration", "0.3", "--allow-overrun", "--out", str(out),
                                  "-q"])
    assert r.exit_code == 0, r.output
    import json

    t = json.loads((out / "summary.json").read_text())["target"]
    assert 0 < t["stack_used_octets"] <= t["stack_bound_octets"] == bound


def test_a_branch_named_after_an_absolute_symbol_is_read_by_its_address():
    """objdump names an address after any symbol of its value: with STACK_SIZE = 0x4000
    and a function spanning 0x4000 (the planar3 Cortex-M7 image), its own branches read
    `<STACK_SIZE+0x10>` and one to the function at 0x4000 `<STACK_SIZE>`. Read by address:
    the first is a branch within the function, the second a tail call to `g`."""
    text = (
        "00003ff0 <f>:\n"
        "    3ff0:\tpush\t{r4, lr}\n"
        "    3ff2:\tbcc.n\t4010 <STACK_SIZE+0x10>\n"
        "    3ff4:\tb.n\t4000 <STACK_SIZE>\n"
        "00004000 <g>:\n"
        "    4000:\tsub\tsp, #8\n"
        "    4002:\tbx\tlr\n")
    funcs = sb.parse(text)
    assert funcs["f"].calls == {"g"} and funcs["f"].frame == 8
    assert sb.deepest(funcs, "f")[:2] == (16, ["f", "g"])
