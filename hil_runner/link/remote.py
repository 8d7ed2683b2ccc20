"""The controller behind a link: host firmware on a pty (PIL) or a board on a serial port
(HIL), spoken to with the wire protocol; timeouts, retries and resynchronisation. The
transports are link/transports.py's, fault injection link/faults.py's.

``RemoteController`` has the same ``step``/``snapshot`` as the ctypes controller, so the
closed loop does not know which one it drives.
"""

from __future__ import annotations

import struct
import time
from collections import Counter

import numpy as np

from contract.manifest import FAULT_KINDS, telemetry_piece

from ..package import Package
from . import protocol as wire
from .transports import LinkError


class RemoteController:
    """The controller on the other end of a link, lock-step: one MEASUREMENT out, one
    COMMAND and one TELEMETRY back per period, matched by sequence number."""

    def __init__(self, pkg: Package, transport, timeout: float = 0.05, retries: int = 20,
                 pace: float | None = None, telemetry_every: int = 1, trajectory=None):
        self.pkg, self.t = pkg, transport
        self.timeout, self.retries, self.pace = timeout, retries, pace
        self.rx = wire.Deframer()
        self.seq = 0
        self.counts: Counter = Counter()
        self.latency: list[float] = []
        self.step_time_us: list[float] = []
        self._snap = np.zeros(len(pkg.a_d_names) + len(pkg.a_k_names) + pkg.n)
        self._pieces = np.zeros_like(self._snap)  # the snapshot being received
        bits = {f["name"]: f["bit"] for f in pkg.manifest["controller"]["faults"]}
        self.watchdog_bit, self.cpu_fault_bit = bits["WATCHDOG"], bits.get("CPU", 0)
        self._next = None
        self.telemetry_every = max(1, int(telemetry_every))
        self.trajectory = trajectory  # a scenario Circle: the firmware computes x_d
        self._k = 0  # steps since LINK (the firmware counts the same)
        self.rtt: float | None = None  # running mean of the round trip, s
        sizes = pkg.manifest["protocol"]["payload_octets"]
        # shortest payload each answer must have to be read (shorter: damaged or echoed)
        self._min_payload = {wire.TYPES[k]: sizes[k] for k in ("HELLO", "COMMAND", "STATS",
                                                           "ACK")}
        # TELEMETRY comes in pieces (step() checks each piece's size)
        self._min_payload[wire.TYPES["TELEMETRY"]] = 4

    # -- framing
    def _send(self, type_: int, payload: bytes = b"") -> int:
        self.seq = (self.seq + 1) & 0xFFFF
        self._frame = wire.encode(type_, self.seq, payload)
        self.t.write(self._frame)
        return self.seq

    def _frames(self, timeout: float):
        data = self.t.read(timeout)
        for chunk in self.rx.feed(data):
            try:
                yield wire.decode(chunk)
            except wire.FrameError as exc:
                self.counts[f"rx_{exc.kind}_errors"] += 1

    def _request(self, type_: int, payload: bytes, want: set[int], what: str) -> dict:
        """Send and collect one frame of each type in ``want`` with our seq; retry.

        What arrived is kept across attempts (COMMAND of one attempt and TELEMETRY of
        the next make a whole answer: the firmware answers a retried seq from its
        cache). The wait per attempt follows the measured round trip (4x its running
        mean, at least 2 ms, at most --timeout) and doubles on each retry."""
        seq = self._send(type_, payload)
        sent = self._frame
        got: dict[int, wire.Frame] = {}
        echoes = 0
        wait = self.timeout if self.rtt is None else min(self.timeout, max(0.002, 4 * self.rtt))
        for attempt in range(self.retries + 1):
            if attempt:
                self.counts["retries"] += 1
                self.t.write(sent)  # same seq: the firmware answers from its cache
                wait = min(self.timeout, 2 * wait)
            t_send = time.monotonic()
            deadline = t_send + wait
            while time.monotonic() < deadline:
                for f in self._frames(deadline - time.monotonic()):
                    if f.type == type_ and f.seq == seq and f.payload == payload and \
                            type_ not in want:
                        echoes += 1  # our own frame came back: a loopback, not a board
                        continue
                    if f.type == wire.TYPES["NACK"]:
                        if len(f.payload) < 8:
                            self.counts["rx_bad_payload"] += 1
                            continue
                        reason, about = struct.unpack("<II", f.payload[:8])
                        if reason == 4:
                            raise LinkError(f"the firmware speaks another protocol version "
                                            f"(it got v{about} from us and refused it): build "
                                            f"and flash the firmware of {self.pkg.path}")
                        hint = (f": it was built by another version of codegen; build and "
                                f"flash the firmware of {self.pkg.path}" if reason == 3 else "")
                        raise LinkError(f"the firmware refused {wire.NAMES.get(about, about)}: "
                                        f"{wire.NACK_REASONS.get(reason, reason)}{hint}")
                    if f.type == wire.TYPES["COMMAND"] and self._unsolicited(f):
                        # the watchdog's own COMMAND (step time -1) is never an answer,
                        # whatever its seq: it carries zero torque, not a step's
                        if self._flags(f) & self.cpu_fault_bit:
                            raise LinkError(self._fault_report())
                        self.counts["watchdog_commands"] += 1
                    elif f.seq == seq and f.type in want:
                        if len(f.payload) < self._min_payload.get(f.type, 0):
                            if f.type == type_ and f.payload == payload:
                                echoes += 1
                            else:
                                self.counts["rx_bad_payload"] += 1
                            continue
                        if f.type in got:  # a resent answer: the first one stands
                            self.counts["rx_duplicates"] += 1
                            continue
                        got[f.type] = f
                    elif f.type == wire.TYPES["COMMAND"] and len(f.payload) >= 4 * \
                            (self.pkg.n + 1) and self._flags(f) & self.watchdog_bit:
                        self.counts["watchdog_commands"] += 1
                    else:
                        self.counts["rx_stale"] += 1  # an answer to an earlier request
                if want <= set(got):
                    rtt = time.monotonic() - t_send
                    self.rtt = rtt if self.rtt is None else 0.9 * self.rtt + 0.1 * rtt
                    return got
            self.counts["timeouts"] += 1
        if echoes:
            raise LinkError(f"the port sends back what we write ({echoes} of our own frames "
                            f"came back to {what}): it is a loopback or echo, not the "
                            "firmware: check the port name and the cable")
        raise LinkError(f"no answer to {what} after {self.retries + 1} tries (last wait "
                        f"{wait * 1e3:.0f} ms): is the firmware running, the port and baud "
                        "rate right?")

    # -- session
    def hello(self) -> dict:
        got = self._request(wire.TYPES["HELLO"], b"", {wire.TYPES["HELLO"]}, "HELLO")
        payload = got[wire.TYPES["HELLO"]].payload
        vals = struct.unpack("<8I", payload[:32])
        info = dict(zip(("version", "n", "m", "p", "nk", "bits", "spec_hash", "max_payload"),
                        vals, strict=True))
        names = self.pkg.manifest["protocol"].get("fault_record", [])
        if names and len(payload) >= 32 + 4 * len(names):
            record = dict(zip(names, struct.unpack_from(f"<{len(names)}I", payload, 32),
                              strict=True))
            info["fault"] = record if record["fault_count"] else None
        proto = self.pkg.manifest["protocol"]
        if info["version"] != wire.VERSION:
            raise LinkError(f"the firmware speaks protocol v{info['version']}, this runner "
                            f"v{wire.VERSION}: rebuild the firmware from this package")
        want = {"n": self.pkg.n, "m": self.pkg.m, "p": len(self.pkg.a_d_names),
                "nk": len(self.pkg.a_k_names), "spec_hash": proto["spec_hash32"]}
        wrong = [k for k, v in want.items() if info[k] != v]
        if wrong:
            raise LinkError(f"the firmware was built for another robot or spec ({', '.join(wrong)}"
                            f" differ): build and flash the firmware of {self.pkg.path}")
        return info

    def configure(self, config) -> None:
        # the log's estimates until the first TELEMETRY snapshot is whole: the initial ones
        p, nk = len(self.pkg.a_d_names), len(self.pkg.a_k_names)
        self._snap[:p], self._snap[p:p + nk] = config.a_d0, config.a_k0
        proto = self.pkg.manifest["protocol"]
        status = 0
        for piece in wire.config_frames(
                wire.pack_config(config, self.pkg.manifest["controller"]["config_fields"]),
                proto["config_piece_words"]):
            got = self._request(wire.TYPES["CONFIG"], piece, {wire.TYPES["ACK"]}, "CONFIG")
            status = struct.unpack("<I", got[wire.TYPES["ACK"]].payload[:4])[0]
        if status:  # the last piece's ACK: the controller's init status
            raise LinkError("the firmware's controller rejected the config (a gain, period "
                            "or bound is non-finite or out of range)")

    def link(self) -> None:
        """LINK: TELEMETRY every k-th step and/or the on-target reference. Sent after
        CONFIG only when either differs from the default (the firmware's own)."""
        if self.telemetry_every == 1 and self.trajectory is None:
            return
        m, tr = self.pkg.m, self.trajectory
        hold = [0.0] * m
        if tr is not None:
            for i, v in tr.hold.items():
                hold[i] = float(v)
        head = struct.pack("<4I", self.telemetry_every, int(tr is not None),
                           *(tr.axes if tr is not None else (0, 1)))
        vals = [*(tr.center if tr is not None else (0.0, 0.0)),
                tr.radius if tr is not None else 0.0, tr.omega if tr is not None else 0.0,
                *hold]
        got = self._request(wire.TYPES["LINK"], head + wire.pack_f32(vals),
                            {wire.TYPES["ACK"]}, "LINK")
        if struct.unpack("<I", got[wire.TYPES["ACK"]].payload[:4])[0]:
            raise LinkError("the firmware refused the LINK settings")
        self._k = 0

    def _flags(self, f) -> int:
        """A COMMAND's flags of this step (its latched flags are the upper half)."""
        return struct.unpack_from("<I", f.payload, 4 * self.pkg.n)[0] & 0xFFFF

    def _fault_report(self) -> str:
        """The firmware said it stopped on a processor fault (and resets): read its
        record from the HELLO after the reset, for the error."""
        self.counts["fault_commands"] += 1
        time.sleep(0.05)  # the reset
        try:
            fault = self.hello().get("fault")
        except LinkError as exc:
            fault, why = None, f" (no HELLO after it: {exc})"
        else:
            why = ""
        said = describe_fault(fault) if fault else "no record of it after the reset" + why
        return ("the firmware stopped on a processor fault: it sent zero torque and reset ("
                f"{said}); it needs a CONFIG again. Look up the pc in the image's "
                "firmware.map or with arm-none-eabi-addr2line -e firmware.elf")

    def _unsolicited(self, f) -> bool:
        """A COMMAND the watchdog sent on its own: its step time is -1 (firmware.c)."""
        at = 4 * (self.pkg.n + 1)
        return len(f.payload) >= at + 4 and struct.unpack_from("<f", f.payload, at)[0] < 0

    def stats(self) -> dict:
        got = self._request(wire.TYPES["STATS"], b"", {wire.TYPES["STATS"]}, "STATS")
        payload = got[wire.TYPES["STATS"]].payload
        names = self.pkg.manifest["protocol"]["counters"]
        return dict(zip(names, struct.unpack(f"<{len(names)}I", payload[:4 * len(names)]),
                        strict=True))

    # -- the controller interface of the loop
    def step(self, t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d):
        if self.pace is not None:  # real time: one period per step
            now = time.monotonic()
            if self._next is None:
                self._next = now
            if now < self._next:
                time.sleep(self._next - now)
            else:
                self.counts["late_periods"] += now - self._next > self.pace
            self._next += self.pace
        if self.trajectory is not None:  # the firmware computes the reference itself
            payload = wire.pack_f32([t, *q, *q_dot, *x, *x_dot])
        else:
            payload = wire.pack_f32([t, *q, *q_dot, *x, *x_dot, *x_d, *x_dot_d, *x_ddot_d])
        # TELEMETRY in pieces: piece j of the snapshot taken j steps ago (firmware.c)
        first, last = telemetry_piece(self._snap.size, self.telemetry_every, self._k)
        telemetry = first < last
        want = {wire.TYPES["COMMAND"], wire.TYPES["TELEMETRY"]} if telemetry else \
            {wire.TYPES["COMMAND"]}
        t0 = time.perf_counter()
        got = self._request(wire.TYPES["MEASUREMENT"], payload, want, "MEASUREMENT")
        self._k += 1
        self.latency.append(time.perf_counter() - t0)
        n = self.pkg.n
        cmd = got[wire.TYPES["COMMAND"]].payload
        tau = np.array(wire.unpack_f32(cmd[:4 * n]), dtype=np.float64)
        word = struct.unpack_from("<I", cmd, 4 * n)[0]
        self.step_time_us.append(struct.unpack_from("<f", cmd, 4 * n + 4)[0])
        if telemetry:  # the estimates hold their last value until a snapshot is whole
            piece = wire.unpack_f32(got[wire.TYPES["TELEMETRY"]].payload)
            if len(piece) != last - first:
                raise LinkError(f"a TELEMETRY piece of {len(piece)} values where "
                                f"{last - first} were due: is the firmware this package's?")
            self._pieces[first:last] = piece
            if last == self._snap.size:
                self._snap[:] = self._pieces
        return tau, word & 0xFFFF

    def snapshot(self) -> np.ndarray:
        return self._snap

    def latency_summary(self) -> dict:
        if not self.latency:
            return {}
        us = np.array(self.latency) * 1e6
        return {"round_trip_us": {"mean": float(us.mean()), "p50": float(np.median(us)),
                                  "p99": float(np.percentile(us, 99)), "max": float(us.max())},
                "firmware_step_us": {"mean": float(np.mean(self.step_time_us)),
                                     "max": float(np.max(self.step_time_us))}}


def counter64(fw_stats: dict, name: str) -> int:
    """A STATS sum sent as two 32-bit counters, ``<name>_lo`` and ``<name>_hi``."""
    return fw_stats[f"{name}_lo"] + (fw_stats[f"{name}_hi"] << 32)


def firmware_time(fw_stats: dict | None, ts: float) -> dict:
    """A board's own account of its work (STATS), in its timer's ticks and as time: the
    step and the whole firmware a period (mean, worst), their share of Ts, its overruns.
    On the STM32F405 part the ticks are the core's cycles (DWT CYCCNT at 168 MHz); on the
    host, nanoseconds. (An emulated board's ticks are instructions: qemu.profile.)"""
    if not fw_stats or not fw_stats.get("periods") or not fw_stats.get("tick_hz"):
        return {}
    hz, periods, steps = fw_stats["tick_hz"], fw_stats["periods"], max(1, fw_stats["steps"])
    whole, step = counter64(fw_stats, "period_ticks_sum"), counter64(fw_stats, "step_ticks_sum")
    mean, worst = whole / periods, fw_stats["period_ticks_max"]
    return {"tick_hz": hz, "periods": periods,
            "step_ticks_mean": step / steps, "step_ticks_max": fw_stats["step_ticks_max"],
            "period_ticks_mean": mean, "period_ticks_max": worst,
            "period_us_mean": 1e6 * mean / hz, "period_us_max": 1e6 * worst / hz,
            "share_of_period_mean": mean / hz / ts, "share_of_period_max": worst / hz / ts,
            "overruns": fw_stats.get("overruns", 0)}


def describe_fault(record: dict) -> str:
    """One line of a HELLO's fault record (docs/target.md: reading a fault)."""
    kind = FAULT_KINDS.get(record["fault_kind"], f"exception {record['fault_kind']}")
    where = f" at pc 0x{record['fault_pc']:08x}" if record["fault_pc"] else ""
    addr = f", address 0x{record['fault_address']:08x}" if record["fault_address"] else ""
    return (f"{kind}{where}{addr}, CFSR 0x{record['fault_cfsr']:08x}, HFSR "
            f"0x{record['fault_hfsr']:08x}; {record['fault_count']} fault(s) since power-up")
