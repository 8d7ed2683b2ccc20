"""The firmware sources (generated/<name>/firmware/): protocol, core, HALs, Makefile.

Message codes, NACK reasons and counters are data in ``contract.manifest``, shared
with the runner's end of the protocol (hil_runner.link.protocol); the manifest records
them and HELLO checks them, so the two ends cannot disagree silently.
docs/protocol.md is the spec.
"""

from __future__ import annotations

from contract.firmware_targets import CORTEX_M4_QEMU, CORTEX_M_TARGETS, STM32F405_QEMU
from contract.manifest import MESSAGE_TYPES, NACK_REASONS, NO_BOUND_TEXT

from .controller import dims

TEMPLATES = ("protocol.h", "protocol.c", "firmware.h", "firmware.c", "hal_posix.c",
             "hal_c2000.c", "hal_cortex_m.c", "cortex_m4.ld", "fuzz_receive.c",
             "F2837xD_RAM.cmd", "Makefile")


# templates that also make the STM32F405's files: its HAL and memory map are the
# Cortex-M templates rendered with its registers
ALSO_MAKES = {"hal_cortex_m.c": STM32F405_QEMU.hal, "cortex_m4.ld": STM32F405_QEMU.linker_script}

CRC_POLY = 0x1021  # CRC-16/CCITT-FALSE (docs/protocol.md)


def crc_table() -> list[int]:
    """The 256 remainders of CRC-16/CCITT-FALSE's polynomial for each leading octet:
    protocol.c's CRC then takes one lookup an octet instead of eight shifts (about 75
    instructions an octet bit by bit on a Cortex-M4)."""
    out = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY if crc & 0x8000 else crc << 1) & 0xFFFF
        out.append(crc)
    return out


def config_spans(fields: list[dict]) -> list[dict]:
    """The config's fields, each with the index of its first element in a CONFIG (the
    struct's order, one element a value)."""
    out, start = [], 0
    for f in fields:
        out.append({**f, "start": start})
        start += f["count"]
    return out


def render_firmware(env, manifest: dict) -> dict[str, str]:
    """firmware/*, by file name, from the manifest (its protocol and controller entries);
    the message and NACK tables' texts are the contract's."""
    robot, proto = manifest["robot"], manifest["protocol"]
    ts = proto["default_ts"]
    ctx = dict(robot=robot, P=robot.upper(), **dims(manifest),
               cp=manifest["controller"]["prefix"]["float"],
               version=proto["version"], codegen_version=manifest["versions"]["manipgen"],
               types=MESSAGE_TYPES, nack_reasons=NACK_REASONS,
               counters=proto["counters"], max_payload=proto["max_payload"],
               fault_record=proto["fault_record"],
               max_tx_payload=proto["max_tx_payload"],
               config_spans=config_spans(manifest["controller"]["config_fields"]),
               config_words=proto["config_words"],
               config_piece_words=proto["config_piece_words"],
               spec_hash=proto["spec_hash32"], ts=repr(ts), ts_us=int(round(ts * 1e6)),
               spec_file=manifest["spec_file"], baud=proto["default_baud"],
               no_bound=NO_BOUND_TEXT, m4=CORTEX_M4_QEMU,
               crc_rows=[", ".join(f"0x{v:04X}u" for v in crc_table()[r:r + 8])
                         for r in range(0, 256, 8)],
               cortex_m=[cortex_m_rule(t) for t in CORTEX_M_TARGETS])
    out = {f"firmware/{name}": env.get_template(f"firmware/{name}.j2").render(
        **ctx, stm32=False, board=CORTEX_M4_QEMU) for name in TEMPLATES}
    # the STM32F405's HAL and memory map: the Cortex-M templates with its registers
    for template, name in ALSO_MAKES.items():
        out[f"firmware/{name}"] = env.get_template(f"firmware/{template}.j2").render(
            **ctx, stm32=True, board=STM32F405_QEMU)
    return out


def cortex_m_rule(target) -> dict:
    """What the Makefile's rule for a bare-metal Cortex-M target needs: its make target,
    the variables' prefix (M4, M7), the CPU's name and its flags."""
    var = target.make_target.replace("cortex-", "").upper()
    cpu = {"cortex-m4": "Cortex-M4F", "cortex-m7": "Cortex-M7",
           "stm32f405": "STM32F405 (Cortex-M4F)"}[target.make_target]
    return {"rule": target.make_target, "var": var, "cpu": cpu, "target": target,
            "flags": make_variable(f"{var}_FLAGS", target.cflags)}


def make_variable(name: str, words: tuple[str, ...], width: int = 97) -> str:
    """``NAME := words`` for a Makefile, continued over lines of at most ``width``
    characters before the backslash."""
    lines, line = [], f"{name} :="
    for word in words:
        if len(line) + 1 + len(word) > width:
            lines.append(line)
            line = " "
        line += " " + word
    return " \\\n".join([*lines, line])
