"""Cycles from the instruction mix (hil_runner/link/cycles.py, ``pil --cycles``).

The prices are the Cortex-M4 Technical Reference Manual's (table 3-1: a load 2 cycles,
a load or store after one 1, a multiply 1, a taken branch 1 + P; the FPU's table 7-1:
VDIV 14) and RM0090's 5 wait states at 168 MHz; the trace's instruction counts are
checked against the firmware's own STATS (the emulator's instruction clock)."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from conftest import ROOT, need_tool

from hil_runner.cli import main
from hil_runner.link import cycles

# one block as QEMU's in_asm log prints it: two loads, a multiply, a divide, a branch
BLOCK = """\
IN: f
0x00000100:  6823       ldr      r3, [r4]
0x00000102:  6862       ldr      r2, [r4, #4]
0x00000104:  fb03 f302  mul      r3, r3, r2
0x00000108:  ee80 0a01  vdiv.f32 s0, s0, s2
0x0000010c:  d1f8       bne      #0x100
"""


def _insns(text: str) -> list[cycles.Insn]:
    return [i for i in map(cycles.parse_insn, text.splitlines()) if i is not None]


def test_a_block_is_priced_by_the_cortex_m4_timings():
    block = cycles.price(_insns(BLOCK))
    # ldr 2, ldr after a load 1, mul 1, vdiv 14, bne not taken 1
    assert block.static_estimate == 2 + 1 + 1 + 14 + 1
    assert (block.taken_estimate, block.taken_bound) == (2, 3)  # P = 2, and 3 at worst
    assert dict(block.mix) == {"load": 2, "multiply, divide": 1,
                               "fp divide, square root": 1, "branch": 1}
    assert block.lines == ((0x100 // 16, 19),)  # all in one 16-octet flash line


def test_register_lists_literal_loads_and_conditions_are_read():
    push, pop, lit, vpush, beq = _insns(
        "0x00000200:  b5f0       push     {r4, r5, r6, r7, lr}\n"
        "0x00000202:  bdf0       pop      {r4, r5, r6, r7, pc}\n"
        "0x00000204:  4a01       ldr      r2, [pc, #4]\n"
        "0x00000206:  ed2d 8b10  vpush    {d8, d9, d10, d11, d12, d13, d14, d15}\n"
        "0x0000020a:  d0f9       beq.n    #0x200\n")
    assert cycles.execute_cycles(push, None, False, 2) == 1 + 5
    assert cycles.execute_cycles(pop, None, True, 2) == 1 + 5 + 2  # loads pc: refill
    assert lit.literal == ((0x204 + 4) & ~3) + 4
    assert cycles.execute_cycles(vpush, None, False, 2) == 1 + 8
    assert (beq.op, beq.cond) == ("b", True)


def test_flash_wait_states_hit_a_cold_line_and_vanish_when_cached():
    # 8 two-octet ALU instructions: one line each 16 octets, so two lines of 8 cycles
    text = "".join(f"0x{0x300 + 2 * k:08x}:  2000       movs     r0, #0\n" for k in range(16))
    block = cycles.price(_insns(text))
    pricer = cycles.Pricer()
    cold = pricer.block(block, next_pc=None, entered=False)
    # the first line reached by a jump waits 5 states; the second was prefetched while
    # the first ran its 8 cycles (more than the 6 a flash read takes): no wait
    assert cold.estimate == 16 + cycles.WAIT_STATES
    pricer.line = -1  # come back by a jump: both lines now in the I-cache
    warm = pricer.block(block, next_pc=None, entered=False)
    assert warm.estimate == 16
    assert warm.bound == 16 + cycles.WAIT_STATES  # the bound misses every jump target


def test_an_exception_costs_its_entry_and_return():
    block = cycles.price(_insns(BLOCK))
    pricer = cycles.Pricer()
    pricer.icache.hit(0x100 // 16)
    plain = pricer.block(block, None, entered=False).estimate
    pricer.line = -1
    assert pricer.block(block, None, entered=True).estimate == plain + 12 + 10


def test_the_trace_reader_cuts_rewound_and_counted_blocks():
    trace = (BLOCK + "\nTrace 0: 0x7f00 [00000000/00000100/00000010/ff020200] f\n"
             "cpu_io_recompile: rewound execution of TB to 00000104\n"
             "IN: f\n0x00000104:  fb03 f302  mul      r3, r3, r2\n"
             "\nTrace 0: 0x7f10 [00000000/00000104/00000010/ff038201] f\n"
             "Trace 0: 0x7f00 [00000000/00000100/00000010/ff020200] f\n"
             "Trace 0: 0x7f20 [00000000/00000100/00000010/ff020202] f\n"
             "Trace 0: 0x7f30 [00000000/00000900/00000010/ff020200] g\n"
             "Trace 0: 0x7f00 [00000000/00000100/00000010/ff020200] f\n"
             "Stopped execution of TB chain before 0x7f00 [00000100] f\n")
    got = list(cycles.blocks(trace.splitlines()))
    # the first run stopped before the I/O access at 0x104, which then ran alone; the
    # third is the whole block; the fourth (counted to 2: a translation never shown)
    # and the fifth are unknown; the last never ran (an interrupt was taken first)
    assert [b.instructions if b else None for b in got] == [2, 1, 5, None, None]


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    need_tool("arm-none-eabi-gcc", "the Cortex-M4F cross compiler (gcc-arm-none-eabi)")
    need_tool("qemu-system-arm", "the emulated Cortex-M4F board (qemu-system-arm)")
    out = tmp_path_factory.mktemp("cycles") / "rvs"
    r = CliRunner().invoke(main, ["pil", "--target", "cortex-m4-qemu", "--robot",
                                  str(ROOT / "generated" / "planar3"), "--scenario",
                                  str(ROOT / "scenarios" / "paper.yaml"), "--controller",
                                  "rvs", "--duration", "0.25", "--cycles", "--out", str(out)])
    assert r.exit_code == 0, r.output
    return json.loads((out / "summary.json").read_text())["target"], r.output


def test_the_trace_counts_what_the_firmware_counts(paper_run):
    target, output = paper_run
    c = target["cycles"]
    assert c["periods"] >= 40 and c["unknown_blocks"] == 0
    whole, step = c["whole_firmware"], c["step"]
    # the firmware times with a 40-instruction tick, and its idle time once per wake
    assert whole["instructions_mean"] == pytest.approx(
        target["instructions_per_period_mean"], rel=0.03)
    assert step["instructions_mean"] == pytest.approx(
        target["instructions_per_step_mean"], rel=0.03)
    for part in (whole, step):
        assert part["instructions_mean"] < part["cycles_estimate_mean"] \
            <= part["cycles_bound_mean"]
        assert 1.0 < part["cycles_per_instruction"] < 3.0
        assert sum(part["mix_per_period"].values()) == pytest.approx(
            part["instructions_mean"])
    assert "planar3_float_ctrl_step" in whole["cycles_by_function"]
    assert "cycles at 168 MHz" in output


def test_cycles_are_refused_where_no_model_prices_them(tmp_path):
    r = CliRunner().invoke(main, ["pil", "--target", "cortex-m7-qemu", "--cycles",
                                  "--robot", str(ROOT / "generated" / "planar3"),
                                  "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "cortex-m4-qemu" in r.output, r.output
    assert not (tmp_path / "x").exists()


def test_a_worst_period_past_ts_on_the_part_is_named():
    """What ends a run with exit 4 unless --allow-overrun: the cycle estimate's worst
    period past Ts, else the instruction count's."""
    from hil_runner.cli.link import _over_the_part

    fits = {"fits_part": True, "instructions_per_period_max": 1e4}
    assert _over_the_part(fits) == ""
    assert "instructions" in _over_the_part({**fits, "fits_part": False})
    late = {"whole_firmware": {"share_of_period_estimate_max": 1.3}}
    assert "130 % of Ts" in _over_the_part({**fits, "cycles": late})
    early = {"whole_firmware": {"share_of_period_estimate_max": 0.3}}
    assert _over_the_part({**fits, "cycles": early}) == ""
