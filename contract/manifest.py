"""The package manifest (``generated/<name>/manifest.json``) and the vocabulary in it.

The generator writes these tables into the C (headers, firmware) and into the
manifest; the runner rebuilds struct layouts and the wire protocol from the manifest
and checks them against the C's own ``sizeof`` and HELLO. Both sides import the
tables from here, so there is one copy of each.

Schema versions: ``SCHEMA_VERSION`` changes when a field the runner reads changes
meaning or becomes required; a package with another schema is refused with the command
that remakes it, so no reader keeps a branch for packages of an earlier codegen.
Schema 2 requires every field listed in REQUIRED (schema 1 let the lanes, the CasADi
file, the controller's prefixes, the firmware's baud rate and the plant's methods be
absent).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

from .laws import LAWS
from .located import InputError, read_bounded
from .manifest_schema import manifest_problem

SCHEMA_VERSION = 2
MARKER = "manipgen"  # manifest["generator"]: a folder holding it is codegen's to replace
# the double kernels four states at a time (generator/emit/lanes.py writes the file, the
# runner's c/batch.c, whose BATCH_LANES this is, runs it); manifest["lanes"]
LANES_FILE, LANES = "kernels_lanes.c", 4
CASADI_FILE = "functions.casadi"  # the package's CasADi functions of q, serialised
# "no bound": the projection box and torque limits of a config that has none, as the C
# builds spell it (float's largest is 3.4e38, so the float build holds it too)
NO_BOUND_TEXT = "1e30"
NO_BOUND = float(NO_BOUND_TEXT)

# plant.py's functions (the numpy plant, printed from SymPy): (name, the kernel whose
# output it equals, that output's index, doc); codegen prints them, codegen verify
# compares each with its kernel
PLANT_FUNCTIONS = (
    ("mass_matrix", "mass", 0, "M(q), the mass matrix."),
    ("coriolis", "coriolis", 0, "C(q, qd) from Christoffel symbols."),
    ("gravity", "gravity", 0, "G(q), the gravity torque."),
    ("friction", "friction", 0, "F(qd), viscous and Coulomb friction."),
    ("fk", "fk", 0, "x = f(q; a_k), task coordinates (a_k defaults to the true A_K)."),
    ("jacobian", "jacobian", 0, "J(q; a_k), the task Jacobian (a_k defaults to A_K)."),
    ("jacobian_dot", "jacobian_dot", 0,
     "J_dot(q, qd; a_k) = sum_j dJ/dq_j qd_j (a_k defaults to A_K)."),
    ("regressor_d", "regressor_d", 0,
     "Y_d(q, qd, qd_r, qdd_r): Y_d A_D = M qdd_r + C qd_r + G + F."),
    ("regressor_k", "regressor_k", 0, "Y_k(q, v): J(q; a_k) v = Y_k a_k + y_0."),
    ("kinematic_offset", "regressor_k", 1, "y_0(q, v): the part of J v free of a_k."),
)


# -- controllers (docs/controllers.md; each law's record is in contract/laws.py)
KINDS = {law.name: law.code for law in LAWS}
SAFE_MODES = {"zero": 0, "gravity": 1}
SAFE_MODE_DOCS = {"zero": "tau = 0",
                  "gravity": "tau = Y_d(q, 0, 0, 0) a_d_hat with the last good a_d_hat"}


@dataclass(frozen=True)
class Fault:
    name: str
    bit: int
    doc: str


FAULTS = (
    Fault("INPUT", 0x0001, "non-finite measurement or reference (latches safe mode)"),
    Fault("NUMERIC", 0x0002, "non-finite torque or adaptation rate (latches safe mode)"),
    Fault("SINGULAR", 0x0004, "J_hat past the singularity bound: damped inverse used"),
    Fault("SATURATED", 0x0008, "torque clipped at tau_max"),
    Fault("PROJECTED", 0x0010, "an estimate clamped into its [min, max] box"),
    Fault("SAFE_MODE", 0x0020, "safe torque output (a latched INPUT or NUMERIC fault)"),
    Fault("CONFIG", 0x0040, "config rejected by init"),
    Fault("WATCHDOG", 0x0080, "firmware: no valid measurement within the timeout"),
    Fault("CPU", 0x0100, "firmware: a processor fault or the stack guard: zero torque, reset"),
)

# HELLO's fault record (after its eight words): the last processor fault, kept across the
# reset that follows it where the HAL can (the Cortex-M's .noinit RAM); count 0: none
FAULT_RECORD = ("fault_count", "fault_kind", "fault_cfsr", "fault_hfsr", "fault_pc",
                "fault_address")
# fault_kind: the exception number, or the stack guard's
FAULT_KINDS = {3: "HardFault", 4: "MemManage fault", 5: "BusFault", 6: "UsageFault",
               256: "stack overflow (the guard words below the stack were overwritten)"}


@dataclass(frozen=True)
class Field:
    """One member of a C struct; ``ctype`` "real" is the build's float or double."""

    name: str
    ctype: str  # "int32_t" | "real" | "uint16_t" | "uint32_t"
    count: int  # logical length (0 allowed)
    array: bool
    doc: str
    unit: str = "-"

    @property
    def size(self) -> int:  # C has no zero-length arrays
        return max(1, self.count)


def config_fields(n: int, m: int, p: int, nk: int) -> list[Field]:
    """The controller's config struct, in C order, each field with its unit
    (docs/controllers.md). Matrices are column-major."""
    F = Field
    return [
        F("kind", "int32_t", 1, False, "0 RV, 1 RVS, 2 baseline"),
        F("safe_mode", "int32_t", 1, False, "0 zero torque, 1 gravity compensation"),
        F("projection", "int32_t", 1, False, "nonzero: clamp estimates into [min, max]"),
        F("ts", "real", 1, False, "control period Ts [s]", "s"),
        F("alpha", "real", 1, False, "alpha of eq. 5 (RV) or eq. 14 (RVS)", "1/s"),
        F("beta", "real", 1, False, "beta of eq. 12 (RV)"),
        F("cond_max", "real", 1, False, "singularity bound on cond_1(J_hat)"),
        F("damping", "real", 1, False, "mu of the damped inverse", "m/rad (units of J)"),
        F("K", "real", n * n, True, "N x N gain of eq. 10", "N m s/rad"),
        F("Gamma_k", "real", nk * nk, True, "NK x NK kinematic adaptation gain",
          "- (lengths)"),
        F("Gamma_d", "real", p * p, True, "NA x NA dynamic adaptation gain",
          "(unit of a_j)^2 / J"),
        F("W", "real", m * m, True, "M x M task weight (RVS)", "1/m^2 (position rows)"),
        F("Kp", "real", m * m, True, "M x M task stiffness (baseline)", "N/m"),
        F("Kd", "real", m * m, True, "M x M task damping (baseline)", "N s/m"),
        F("a_d0", "real", p, True, "initial a_d_hat", "units of each a_d"),
        F("a_k0", "real", nk, True, "initial a_k_hat", "m"),
        F("a_d_min", "real", p, True, "projection box", "units of each a_d"),
        F("a_d_max", "real", p, True, "projection box", "units of each a_d"),
        F("a_k_min", "real", nk, True, "projection box", "m"),
        F("a_k_max", "real", nk, True, "projection box", "m"),
        F("tau_max", "real", n, True, "symmetric torque limits", "N m"),
    ]


CONFIG_NAMES = tuple(f.name for f in config_fields(0, 0, 0, 0))
CONFIG_UNITS = {f.name: f.unit for f in config_fields(0, 0, 0, 0)}
# the gains a config carries; which of them each law reads is its Law.gains
GAIN_FIELDS = ("alpha", "beta", "K", "Gamma_k", "Gamma_d", "W", "Kp", "Kd")


def state_fields(n: int, p: int, nk: int) -> list[Field]:
    """The readable head of the controller's state struct (after ``cfg``), in C order."""
    F = Field
    return [
        F("a_d_hat", "real", p, True, "dynamic estimate", "units of each a_d"),
        F("a_k_hat", "real", nk, True, "kinematic estimate", "m"),
        F("s", "real", n, True, "s = q_dot - q_dot_r", "rad/s (m/s prismatic)"),
        F("q_dot_r", "real", n, True, "reference joint velocity", "rad/s (m/s prismatic)"),
        F("q_ddot_r", "real", n, True, "its exact time derivative",
          "rad/s^2 (m/s^2 prismatic)"),
        F("tau", "real", n, True, "last torque", "N m (N prismatic)"),
        F("cond", "real", 1, False, "cond_1 of J_hat (M = N) or J_hat J_hat^T (M < N)"),
        F("steps", "uint32_t", 1, False, "steps since init/reset"),
        F("flags", "uint16_t", 1, False, "flags raised by the last step"),
        F("latched", "uint16_t", 1, False, "OR of all flags since init/reset"),
    ]


def controller_entry(n: int, m: int, p: int, nk: int) -> dict:
    return {
        "kinds": KINDS,
        "safe_modes": SAFE_MODES,
        "faults": [asdict(f) for f in FAULTS],
        "config_fields": [asdict(f) for f in config_fields(n, m, p, nk)],
        "state_fields": [asdict(f) for f in state_fields(n, p, nk)],
        "matrix_order": "column-major",
    }


# -- the wire protocol (docs/protocol.md)
PROTOCOL_VERSION = 1
DEFAULT_TS = 0.005  # s; the runner passes the scenario's Ts to the host firmware


@dataclass(frozen=True)
class MessageType:
    name: str
    code: int
    doc: str


MESSAGE_TYPES = (
    MessageType("HELLO", 0x01, "runner: empty; firmware: version, n, m, p, nk, bits, hash, "
                "max payload, the last fault's record"),
    # 0x02 was the whole config in one frame, whose p x p Gamma_d sized the receive
    # buffer; the firmware now answers it NACK "unknown type"
    MessageType("CONFIG", 0x0C, "runner: a piece of the controller config: the index of "
                "its first element, then its elements, 4 octets each"),
    MessageType("MEASUREMENT", 0x03, "runner: t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d"),
    MessageType("COMMAND", 0x04, "firmware: tau, flags | latched << 16, step time [us]"),
    MessageType("TELEMETRY", 0x05, "firmware: a_d_hat, a_k_hat, s"),
    MessageType("RESET", 0x06, "runner: back to the initial estimates"),
    MessageType("ACK", 0x07, "firmware: status, type acknowledged"),
    MessageType("NACK", 0x08, "firmware: reason, type refused"),
    MessageType("STATS", 0x09, "runner: empty; firmware: the counters"),
    MessageType("LINK", 0x0A, "runner: telemetry every k-th step, on-target trajectory"),
    MessageType("DEBUG", 0x0B, "runner, tests only (-DFW_TEST_HOOKS): a fault to inject"),
)
NACK_REASONS = (  # first u32 of a NACK payload; the C names them PROTO_NACK_<name>
    MessageType("NOT_CONFIGURED", 1, "not configured"),
    MessageType("LENGTH", 2, "bad length"),
    MessageType("UNKNOWN_TYPE", 3, "unknown type"),
    MessageType("VERSION", 4, "wrong version"),
)
COUNTERS = ("rx_frames", "rx_crc_errors", "rx_cobs_errors", "rx_length_errors",
            "rx_version_errors", "rx_unknown", "rx_duplicates", "rx_stale", "rx_overflows",
            "watchdog_trips", "steps", "tx_frames",
            # the control step on the target, in the HAL's timer ticks (tick_hz of them a
            # second): the last, the longest and their sum (64 bits in two words); and the
            # stack's high-water mark in octets (0: the HAL does not measure it)
            "step_ticks_last", "step_ticks_max", "step_ticks_sum_lo", "step_ticks_sum_hi",
            "tick_hz", "stack_used",
            # the whole firmware's work per period (from one step's start to the next, less
            # the time the HAL waited for work: parsing, the step, the replies, the
            # interrupts), in the same ticks: the last, the longest, their sum and the
            # periods summed (0 where the HAL does not measure its waiting); the periods
            # whose work exceeded Ts; octets the HAL's receive buffer lost
            "period_ticks_last", "period_ticks_max", "period_ticks_sum_lo",
            "period_ticks_sum_hi", "periods", "overruns", "rx_lost")


MIN_CONFIG_PIECE = 16  # elements: an arm whose MEASUREMENT is shorter still sends 16
# rad/s, m/s: a joint's speed where the spec gives it no velocity limit (excite's motions,
# codegen's Coulomb check)
DEFAULT_SPEED = {"revolute": 2.0, "prismatic": 0.5}


def _measurement_octets(n: int, m: int) -> int:
    """MEASUREMENT's payload: t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d."""
    return 4 * (1 + 2 * n + 5 * m)


def config_words(n: int, m: int, p: int, nk: int) -> int:
    """Elements (4 octets each) of the whole controller config."""
    return sum(f.count for f in config_fields(n, m, p, nk))


def config_piece_words(n: int, m: int, p: int, nk: int) -> int:
    """Elements of a CONFIG frame at most: as many as make it no longer than the largest
    frame the firmware receives each period (MEASUREMENT), so the receive buffer is
    sized by the period, not by a whole config with its p x p Gamma_d (59 x 59 floats
    on a 7-joint arm with friction: 14 KB)."""
    period = _measurement_octets(n, m)
    return min(config_words(n, m, p, nk), max(MIN_CONFIG_PIECE, (period - 4) // 4))


def config_pieces(words: int, piece: int) -> list[tuple[int, int]]:
    """The [first, last) elements of each CONFIG frame of a config of ``words``."""
    return [(first, min(words, first + piece)) for first in range(0, words, piece)]


def payload_sizes(n: int, m: int, p: int, nk: int) -> dict[str, int]:
    """Octets of each payload (4 per element); CONFIG: its longest piece."""
    return {"CONFIG": 4 + 4 * config_piece_words(n, m, p, nk),
            "MEASUREMENT": _measurement_octets(n, m),
            "COMMAND": 4 * (n + 2), "TELEMETRY": 4 * (p + nk + n),
            "HELLO": 4 * (8 + len(FAULT_RECORD)), "DEBUG": 4,
            "STATS": 4 * len(COUNTERS), "ACK": 8, "NACK": 8, "LINK": 4 * (8 + m),
            "MEASUREMENT_SHORT": 4 * (1 + 2 * n + 2 * m)}


MIN_BAUD = 115200  # the firmware's rate at least: the LaunchPad's usual one
STANDARD_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1000000,
                  1500000, 2000000, 3000000)
BITS_PER_OCTET = 10  # 8N1: start, 8 data, stop
LINK_SHARE = 0.8  # of Ts a direction may use: the rest is the step and the turnaround


def encoded_octets(payload: int) -> int:
    """Octets on the wire of one frame: header 6 + payload + CRC 2, COBS (at most one
    more octet per 254), the 0x00 delimiter."""
    frame = 6 + payload + 2
    return frame + 1 + frame // 254 + 1


def telemetry_piece(values: int, every: int, step: int) -> tuple[int, int]:
    """The values [first, last) of TELEMETRY that step ``step`` carries: the snapshot of
    every ``every``-th step goes out over the ``every`` steps from it, ceil(values /
    every) values a step (first == last: none this step; firmware.c does the same)."""
    size = -(-values // every)
    first = min(values, (step % every) * size)
    return first, min(values, first + size)


def link_budget(n: int, m: int, p: int, nk: int, ts: float, baud: int,
                telemetry_every: int = 1, on_target: bool = False) -> dict:
    """Octets per period each way (runner -> firmware: MEASUREMENT, without the reference
    when the firmware computes it, ``on_target``; back: COMMAND, and this period's piece
    of TELEMETRY), the time they take at ``baud`` as a share of ``ts``, and the least
    standard baud rate at which the worst period fits in LINK_SHARE of it. With
    ``telemetry_every`` k, each period carries 1/k of the estimates (firmware.c)."""
    sizes = payload_sizes(n, m, p, nk)
    out_octets = encoded_octets(sizes["MEASUREMENT_SHORT" if on_target else "MEASUREMENT"])
    command = encoded_octets(sizes["COMMAND"])
    # TELEMETRY in pieces over the k periods from each snapshot (the first is the largest)
    every = max(1, telemetry_every)
    spans = (telemetry_piece(p + nk + n, every, j) for j in range(min(every, p + nk + n)))
    pieces = [last - first for first, last in spans if last > first]
    telemetry = encoded_octets(4 * pieces[0])
    back_octets = command + telemetry
    worst = max(out_octets, back_octets) * BITS_PER_OCTET
    least = next((b for b in STANDARD_BAUDS if worst / b <= LINK_SHARE * ts), None)
    share = {"to_firmware": out_octets * BITS_PER_OCTET / baud / ts,
             "from_firmware": back_octets * BITS_PER_OCTET / baud / ts}
    mean_back = command + sum(encoded_octets(4 * c) for c in pieces) / every
    return {"baud": baud, "ts": ts, "telemetry_every": telemetry_every, "on_target": on_target,
            "octets_per_period": {"to_firmware": out_octets, "from_firmware": back_octets},
            "utilisation": share,
            "mean_utilisation": {"to_firmware": share["to_firmware"],
                                 "from_firmware": mean_back * BITS_PER_OCTET / baud / ts},
            "fits": max(share.values()) <= LINK_SHARE, "least_standard_baud": least}


def default_baud(n: int, m: int, p: int, nk: int, ts: float = DEFAULT_TS) -> int:
    """The firmware's baud rate: the least standard one whose period fits at ``ts``
    (at least MIN_BAUD)."""
    least = link_budget(n, m, p, nk, ts, MIN_BAUD)["least_standard_baud"]
    return max(MIN_BAUD, least or STANDARD_BAUDS[-1])


# what the firmware sends (the rest it only receives): its transmit buffers are sized by
# the largest of these, not by a CONFIG with its p x p Gamma_d
FIRMWARE_SENDS = ("HELLO", "COMMAND", "TELEMETRY", "ACK", "NACK", "STATS")
# what it receives with a payload (HELLO, STATS and RESET come empty): its receive buffer
# is sized by the largest, a period's MEASUREMENT (a CONFIG comes in pieces no longer)
FIRMWARE_RECEIVES = ("CONFIG", "MEASUREMENT", "LINK", "DEBUG")


def protocol_entry(n: int, m: int, p: int, nk: int, spec_hash32: int) -> dict:
    sizes = payload_sizes(n, m, p, nk)
    return {"version": PROTOCOL_VERSION, "types": {t.name: t.code for t in MESSAGE_TYPES},
            "counters": list(COUNTERS), "fault_record": list(FAULT_RECORD),
            "payload_octets": sizes,
            "max_payload": max(sizes[t] for t in FIRMWARE_RECEIVES),
            "max_tx_payload": max(sizes[t] for t in FIRMWARE_SENDS),
            "config_words": config_words(n, m, p, nk),
            "config_piece_words": config_piece_words(n, m, p, nk),
            "spec_hash32": spec_hash32,
            "default_ts": DEFAULT_TS, "default_baud": default_baud(n, m, p, nk)}


# -- reading a manifest
class ManifestError(Exception):
    """A folder is not a package this version can use; the message says what to do."""


MAX_MANIFEST = 64 << 20  # bytes: a 12-joint arm's manifest is well under 1 MiB
REQUIRED = ("robot", "n", "task", "joints", "a_d", "a_k", "kernels", "controller", "protocol",
            "plant_step", "spec_sha256", "lanes", "casadi_functions", "versions",
            "spec_copy", "controller.prefix", "protocol.default_baud", "plant_step.parts",
            "plant_step.parts.advance", "plant_step.coulomb_friction",
            "protocol.config_words", "protocol.config_piece_words")


# the sha256 of every manifest text this process found conforming to the schema
_CONFORMING: set[bytes] = set()


def read_manifest(package: str | Path) -> dict:
    """manifest.json of ``package``, checked for the marker, schema and required keys."""
    package = Path(package)
    path = package / "manifest.json"
    remake = "make one with `codegen SPEC --out <folder>`"
    if not path.exists() and not path.is_symlink():
        raise ManifestError(f"{package} is not a generated package (no manifest.json): "
                            f"{remake}")
    try:
        raw = read_bounded(path, MAX_MANIFEST, "manifest")
        manifest = json.loads(raw.decode("utf-8"))
    except InputError as exc:
        raise ManifestError(f"{exc.problems[0]}: regenerate the package with codegen") \
            from None
    except (OSError, ValueError) as exc:
        raise ManifestError(f"{path} is not readable JSON ({exc}): regenerate the package "
                            "with codegen") from None
    if not isinstance(manifest, dict) or manifest.get("generator") != MARKER:
        raise ManifestError(f"{package} was not made by codegen (no '{MARKER}' marker in "
                            f"manifest.json): {remake}")
    schema = manifest.get("schema")
    if schema != SCHEMA_VERSION:
        raise ManifestError(f"{package} has manifest schema {schema!r}, this version reads "
                            f"schema {SCHEMA_VERSION}: regenerate it with "
                            f"`codegen {package}/spec.yaml --out {package}`"
                            if (package / "spec.yaml").is_file() else
                            f"{package} has manifest schema {schema!r}, this version reads "
                            f"schema {SCHEMA_VERSION}: regenerate it with codegen from its spec")
    missing = [k for k in REQUIRED if not _has(manifest, k)]
    if missing:
        raise ManifestError(f"{path} lacks {', '.join(missing)}: regenerate the package")
    key = hashlib.sha256(raw).digest()
    if key not in _CONFORMING:  # the schema check costs ~15 ms a PUMA's manifest
        wrong = manifest_problem(manifest)
        if wrong:
            raise ManifestError(f"{path} is damaged or was edited (at {wrong}): regenerate "
                                "the package with codegen")
        _CONFORMING.add(key)
    return manifest



def _has(manifest: dict, dotted: str) -> bool:
    """``manifest`` holds the entry ``a.b`` (a key of the dict under ``a``)."""
    node = manifest
    for key in dotted.split("."):
        if not isinstance(node, dict) or key not in node:
            return False
        node = node[key]
    return True
