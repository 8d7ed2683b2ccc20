"""The firmware target records (contract/firmware_targets.py) agree with the files every
shipped package holds and with what the CLI offers."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from contract.firmware_targets import FIRMWARE_TARGETS, HOST
from hil_runner.cli import main
from hil_runner.identify.choices import CRITERIA, METHODS

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.parent for p in (ROOT / "generated").glob("*/manifest.json"))


def _make_variable(makefile: str, name: str) -> list[str]:
    m = re.search(rf"^{name}\s*:=((?:.*\\\n)*.*)$", makefile, re.MULTILINE)
    assert m, name
    return m.group(1).replace("\\\n", " ").split()


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.name)
@pytest.mark.parametrize("target", FIRMWARE_TARGETS.values(), ids=lambda t: t.name)
def test_each_package_holds_each_target(package, target):
    fw = package / "firmware"
    makefile = (fw / "Makefile").read_text()
    assert (fw / target.hal).is_file()
    assert re.search(rf"^{re.escape(target.make_target)}:", makefile, re.MULTILINE)
    if target.linker_script:
        assert (fw / target.linker_script).is_file()
        assert target.linker_script in makefile
    if target.cflags:  # the Makefile's flags for it are the record's, word for word
        flag_vars = re.findall(r"^(\w+_FLAGS)\s*:=", makefile, re.MULTILINE)
        assert any(_make_variable(makefile, v) == list(target.cflags) for v in flag_vars)
    if target.core_hz:
        hal = (fw / target.hal).read_text()
        assert f"#define FW_CORE_HZ {target.core_hz}u" in hal


def test_records_are_complete():
    assert HOST.emulator is None
    for t in FIRMWARE_TARGETS.values():
        if t.emulator:  # a bare-metal image on an emulated board
            assert t.linker_script and t.image and t.machine and t.core_hz and t.debian


@pytest.mark.parametrize(("command", "option", "words"), [
    (["pil"], "--target", list(FIRMWARE_TARGETS)),
    (["identify"], "--method", list(METHODS)),
    (["excite"], "--criterion", list(CRITERIA))])
def test_the_cli_offers_each_row(command, option, words):
    out = CliRunner().invoke(main, [*command, "--help"], terminal_width=200).output
    assert f"{option} [{'|'.join(words)}]" in out
    bad = CliRunner().invoke(main, [*command, option, "no-such-word"])
    assert bad.exit_code == 2 and "no-such-word" in bad.output


def test_an_emulated_images_tick_is_the_rate_it_was_built_for():
    """The run folder's instructions a tick, before any STATS, come from the rate the
    emulated image's timer counts at: -DFW_TIMER_HZ where its build sets one (the
    STM32F405 on QEMU: virtual nanoseconds), else the board's core clock."""
    import re

    from contract.firmware_targets import CORTEX_M_TARGETS
    from hil_runner.link.qemu import instructions_per_tick

    for t in CORTEX_M_TARGETS:
        said = [int(m.group(1)) for d in t.emulator_defs
                if (m := re.fullmatch(r"-DFW_TIMER_HZ=(\d+)u", d))]
        assert t.tick_hz == (said[0] if said else t.core_hz), t.name
    stm32 = next(t for t in CORTEX_M_TARGETS if t.name == "stm32f405-qemu")
    assert instructions_per_tick(stm32.tick_hz) == 1.0  # a nanosecond, an instruction
