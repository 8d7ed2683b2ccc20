"""The firmware sources (generated/<name>/firmware/): protocol, core, HALs, Makefile.

Message codes, NACK reasons and counters are data in ``contract.manifest``, shared
with the runner's end of the protocol (hil_runner.protocol); the manifest records
them and HELLO checks them, so the two ends cannot disagree silently.
docs/protocol.md is the spec.
"""

from __future__ import annotations

from pathlib import Path

from contract.manifest import (
    COUNTERS,
    DEFAULT_TS,
    MESSAGE_TYPES,
    NACK_REASONS,
    PROTOCOL_VERSION,
    config_fields,
    default_baud,
    payload_sizes,
    protocol_entry,
)

from ..spec import RobotSpec

TEMPLATES = ("protocol.h", "protocol.c", "firmware.h", "firmware.c", "hal_posix.c",
             "hal_c2000.c", "fuzz_receive.c", "F2837xD_RAM.cmd", "Makefile")


def render_firmware(env, spec: RobotSpec, p: int, version: str) -> dict[str, str]:
    n, m, nk = spec.n, spec.m, len(spec.uncertain)
    sizes = payload_sizes(n, m, p, nk)
    ctx = dict(robot=spec.name, P=spec.name.upper(), n=n, m=m, p=p, nk=nk,
               version=PROTOCOL_VERSION, codegen_version=version, types=MESSAGE_TYPES,
               nack_reasons=NACK_REASONS,
               counters=COUNTERS, max_payload=max(sizes.values()),
               config_fields=config_fields(n, m, p, nk),
               config_words=sizes["CONFIG"] // 4, spec_hash=int(spec.sha256[:8], 16),
               ts=repr(DEFAULT_TS), ts_us=int(round(DEFAULT_TS * 1e6)),
               spec_file=Path(spec.path).name, baud=default_baud(n, m, p, nk))
    return {f"firmware/{name}": env.get_template(f"firmware/{name}.j2").render(**ctx)
            for name in TEMPLATES}


def manifest_entry(spec: RobotSpec, p: int) -> dict:
    return protocol_entry(spec.n, spec.m, p, len(spec.uncertain), int(spec.sha256[:8], 16))
