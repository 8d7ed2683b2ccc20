"""The firmware sources (generated/<name>/firmware/): protocol, core, HALs, Makefile.

Message codes and counters are data here; the manifest records them, and the runner's
Python end of the protocol (hil_runner.protocol) checks the manifest against its own
table, so the two ends cannot disagree silently. docs/protocol.md is the spec.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .controller import config_fields
from .spec import RobotSpec

PROTOCOL_VERSION = 1
DEFAULT_TS = 0.005  # s; the runner passes the scenario's Ts to the host firmware


@dataclass(frozen=True)
class MessageType:
    name: str
    code: int
    doc: str


TYPES = (
    MessageType("HELLO", 0x01, "runner: empty; firmware: version, n, m, p, nk, bits, hash"),
    MessageType("CONFIG", 0x02, "runner: the controller config, 4 octets per element"),
    MessageType("MEASUREMENT", 0x03, "runner: t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d"),
    MessageType("COMMAND", 0x04, "firmware: tau, flags | latched << 16, step time [us]"),
    MessageType("TELEMETRY", 0x05, "firmware: a_d_hat, a_k_hat, s"),
    MessageType("RESET", 0x06, "runner: back to the initial estimates"),
    MessageType("ACK", 0x07, "firmware: status, type acknowledged"),
    MessageType("NACK", 0x08, "firmware: reason, type refused"),
    MessageType("STATS", 0x09, "runner: empty; firmware: the counters"),
)
COUNTERS = ("rx_frames", "rx_crc_errors", "rx_cobs_errors", "rx_length_errors",
            "rx_version_errors", "rx_unknown", "rx_duplicates", "rx_stale", "rx_overflows",
            "watchdog_trips", "steps", "tx_frames")
TEMPLATES = ("protocol.h", "protocol.c", "firmware.h", "firmware.c", "hal_posix.c",
             "hal_c2000.c", "fuzz_receive.c", "F2837xD_RAM.cmd", "Makefile")


def payload_sizes(n: int, m: int, p: int, nk: int) -> dict[str, int]:
    """Octets of each payload (4 per element)."""
    words = sum(f.count for f in config_fields(n, m, p, nk))
    return {"CONFIG": 4 * words, "MEASUREMENT": 4 * (1 + 2 * n + 5 * m),
            "COMMAND": 4 * (n + 2), "TELEMETRY": 4 * (p + nk + n), "HELLO": 32,
            "STATS": 4 * len(COUNTERS), "ACK": 8, "NACK": 8}


def render_firmware(env, spec: RobotSpec, p: int, version: str) -> dict[str, str]:
    n, m, nk = spec.n, spec.m, len(spec.uncertain)
    sizes = payload_sizes(n, m, p, nk)
    ctx = dict(robot=spec.name, P=spec.name.upper(), n=n, m=m, p=p, nk=nk,
               version=PROTOCOL_VERSION, codegen_version=version, types=TYPES,
               counters=COUNTERS, max_payload=max(sizes.values()),
               config_fields=config_fields(n, m, p, nk),
               config_words=sizes["CONFIG"] // 4, spec_hash=int(spec.sha256[:8], 16),
               ts=repr(DEFAULT_TS), ts_us=int(round(DEFAULT_TS * 1e6)),
               spec_file=Path(spec.path).name)
    return {f"firmware/{name}": env.get_template(f"firmware/{name}.j2").render(**ctx)
            for name in TEMPLATES}


def manifest_entry(spec: RobotSpec, p: int) -> dict:
    sizes = payload_sizes(spec.n, spec.m, p, len(spec.uncertain))
    return {"version": PROTOCOL_VERSION, "types": {t.name: t.code for t in TYPES},
            "counters": list(COUNTERS), "payload_octets": sizes,
            "max_payload": max(sizes.values()), "spec_hash32": int(spec.sha256[:8], 16),
            "default_ts": DEFAULT_TS}
