"""PIL and HIL: the host firmware on a pseudo-terminal, the real protocol, faults.

Truths: the float SIL run (the same float controller, the same float32 rounding of
inputs), the firmware's own counters against what was injected, and the protocol spec.
"""

from __future__ import annotations

import json
import os
import struct
import time

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT

from hil_runner.cli import main
from hil_runner.link import hostfw
from hil_runner.link import protocol as wire
from hil_runner.link.remote import RemoteController
from hil_runner.link.transports import FdTransport, LinkError
from hil_runner.package import load_package
from hil_runner.scenario import load_scenario

PKG = ROOT / "generated" / "planar3"
PAPER = ROOT / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def pkg():
    return load_package(PKG)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("linkruns")
    cli = CliRunner()
    out = {}
    for name, args in {
        "sil": ["sil", "--precision", "float"],
        "pil": ["pil"],
        "pil_boot": ["pil", "--boot-config"],
        "pil_faults": ["pil", "--inject", "drop=0.01,corrupt=0.01,duplicate=0.01,reorder=0.01,"
                       "garbage=0.01", "--seed", "5", "--timeout", "0.02"],
    }.items():
        res = cli.invoke(main, [*args, "--robot", str(PKG), "-q", "--out", str(base / name)])
        assert res.exit_code == 0, res.output
        out[name] = base / name
    return out


def _load(d):
    with np.load(d / "log.npz") as log:
        return json.loads((d / "summary.json").read_text()), {k: log[k] for k in log.files}


def test_pil_equals_float_sil(runs):
    """Stated bound: 1e-6 N m on tau and 1e-9 m on x over the 10 s run. Both sides run the
    same float controller on the same float32-rounded inputs, so the bound is met with
    room (measured: identical)."""
    (s_sil, a), (s_pil, b) = _load(runs["sil"]), _load(runs["pil"])
    assert s_pil["mode"] == "pil" and s_pil["steps"] == s_sil["steps"] == 2000
    assert np.abs(a["tau"] - b["tau"]).max() <= 1e-6
    assert np.abs(a["x"] - b["x"]).max() <= 1e-9
    lat = s_pil["link"]["round_trip_us"]
    assert 0 < lat["p50"] <= lat["p99"] <= lat["max"]
    fc = s_pil["link"]["firmware_counts"]
    assert fc["steps"] == 2000
    # the host HAL times its waiting in poll(): every period after the first is counted,
    # and a period's work holds its step (the longest period at least the longest step)
    assert fc["periods"] == 1999 and fc["period_ticks_max"] >= fc["step_ticks_max"] > 0
    total = fc["period_ticks_sum_lo"] + (fc["period_ticks_sum_hi"] << 32)
    assert total >= fc["step_ticks_sum_lo"] + (fc["step_ticks_sum_hi"] << 32) - fc[
        "step_ticks_last"]


def test_firmware_booted_from_an_exported_config_equals_float_sil(runs):
    """The firmware built with the scenario's config compiled in (hil-run export-config)
    runs without any CONFIG frame (a MEASUREMENT before a config is NACKed, so the run
    would stop) and gives the float SIL run exactly."""
    (s_sil, a), (s_boot, b) = _load(runs["sil"]), _load(runs["pil_boot"])
    assert s_boot["steps"] == s_sil["steps"] == 2000
    np.testing.assert_array_equal(a["tau"].astype(np.float32), b["tau"].astype(np.float32))
    assert np.abs(a["x"] - b["x"]).max() <= 1e-9


def test_export_config_writes_commented_c(tmp_path):
    res = CliRunner().invoke(main, ["export-config", "--robot", str(PKG), "--out",
                                    str(tmp_path)])
    assert res.exit_code == 0, res.output
    text = (tmp_path / "planar3_config.c").read_text()
    assert "const planar3_float_ctrl_config_t planar3_boot_config" in text
    for unit in ("[N m s/rad]", "[1/s]", "[s]", "(unit of a_j)^2 / J"):
        assert unit in text, unit
    assert "#ifndef PLANAR3_CONFIG_H" in (tmp_path / "planar3_config.h").read_text()
    again = CliRunner().invoke(main, ["export-config", "--robot", str(PKG), "--out",
                                      str(tmp_path)])
    assert again.exit_code == 2 and "--force" in again.output


def test_pil_survives_injected_faults_and_counts_them(runs):
    s, log = _load(runs["pil_faults"])
    (_, clean) = _load(runs["pil"])
    link = s["link"]
    inj, rc, fc = link["injected"], link["runner_counts"], link["firmware_counts"]
    for kind in ("tx_drop", "tx_corrupt", "tx_duplicate", "tx_reorder", "tx_garbage",
                 "rx_drop", "rx_corrupt"):
        assert inj.get(kind, 0) > 0, kind
    # the controller stepped exactly once per period: retries were answered from the cache
    assert fc["steps"] == 2000 and not s["diverged"]["diverged"]
    assert fc["rx_duplicates"] >= inj["tx_duplicate"]
    assert fc["rx_crc_errors"] + fc["rx_cobs_errors"] + fc["rx_length_errors"] > 0
    assert fc["rx_stale"] > 0
    assert rc["timeouts"] == rc["retries"] > 0
    assert rc.get("rx_crc_errors", 0) + rc.get("rx_cobs_errors", 0) > 0
    # and the run is the fault-free run: faults cost time, never a wrong step
    np.testing.assert_array_equal(log["tau"], clean["tau"])
    assert s["final_position_error"] < 1e-3


@pytest.fixture
def firmware(pkg):
    fw = hostfw.start(pkg, 0.005, watchdog_periods=4)
    yield fw
    fw.stop()


def _raw(fw, data: bytes, wait: float = 0.2) -> list[wire.Frame]:
    os.write(fw.fd, data)
    t = FdTransport(fw.fd)
    d = wire.Deframer()
    frames, end = [], time.monotonic() + wait
    while time.monotonic() < end:
        for chunk in d.feed(t.read(0.02)):
            frames.append(wire.decode(chunk))
    return frames


def test_firmware_resyncs_after_garbage_and_answers(firmware):
    rng = np.random.default_rng(1)
    garbage = bytes(rng.integers(0, 256, 3000, dtype=np.uint8))  # includes zeros and junk
    frames = _raw(firmware, garbage + b"\x00" + wire.encode(wire.TYPES["HELLO"], 9))
    hello = [f for f in frames if f.type == wire.TYPES["HELLO"]]
    assert hello and hello[-1].seq == 9


def test_firmware_nacks_wrong_version_unknown_type_and_early_measurement(firmware, pkg):
    frames = _raw(firmware, wire.encode(wire.TYPES["HELLO"], 1, version=2)
                  + wire.encode(0x55, 2) + wire.encode(wire.TYPES["MEASUREMENT"], 3,
                                                   wire.pack_f32([0.0] * (1 + 6 + 15))))
    nacks = [struct.unpack("<II", f.payload) for f in frames if f.type == wire.TYPES["NACK"]]
    assert (4, 2) in nacks  # wrong version; the second word names the version it got
    assert (3, 0x55) in nacks
    assert (1, wire.TYPES["MEASUREMENT"]) in nacks
    remote = RemoteController(pkg, FdTransport(firmware.fd))
    stats = remote.stats()
    assert stats["rx_version_errors"] == 1 and stats["rx_unknown"] == 1


def test_config_comes_in_pieces_in_order(firmware, pkg):
    """A CONFIG is pieces no longer than a MEASUREMENT (the receive buffer is sized by a
    period's frame, not by the p x p Gamma_d): each piece is ACKed, the one that completes
    the config carries the controller's status; a gap, an overlong piece and the old
    whole-config type (0x02) are refused; a rejected config leaves it unconfigured, and a
    good one sent again configures it."""
    sc = load_scenario(PAPER, pkg)
    proto = pkg.manifest["protocol"]
    fields = pkg.manifest["controller"]["config_fields"]
    assert 4 + 4 * proto["config_piece_words"] <= proto["payload_octets"]["MEASUREMENT"]
    good = wire.pack_config(sc.configs["rv"], fields)
    pieces = wire.config_frames(good, proto["config_piece_words"])
    assert len(pieces) == -(-len(good) // (4 * proto["config_piece_words"])) > 1
    assert b"".join(p[4:] for p in pieces) == good

    def answers(frames: list[bytes], first_seq: int) -> list[tuple]:
        got = _raw(firmware, b"".join(wire.encode(wire.TYPES["CONFIG"], first_seq + k, f)
                                      for k, f in enumerate(frames)), 0.15)
        return [(f.type, f.seq, struct.unpack("<II", f.payload)) for f in got]

    gap = answers([pieces[0], pieces[2]], 10)
    assert gap == [(wire.TYPES["ACK"], 10, (0, wire.TYPES["CONFIG"])),
                   (wire.TYPES["NACK"], 11, (2, wire.TYPES["CONFIG"]))]
    # a piece longer than the receive buffer (a MEASUREMENT's): dropped and counted
    remote = RemoteController(pkg, FdTransport(firmware.fd))
    before = remote.stats()["rx_overflows"]
    too_long = struct.pack("<I", 0) + good[:4 * (proto["config_piece_words"] + 1)]
    assert answers([too_long], 20) == []
    assert remote.stats()["rx_overflows"] == before + 1
    # the old whole-config type: unknown (one as long as this arm's config is overlong)
    old = _raw(firmware, wire.encode(0x02, 30, good[:40]), 0.1)
    assert [struct.unpack("<II", f.payload) for f in old] == [(3, 0x02)]
    # ts (element 3) negative: the completing piece's ACK says FAULT_CONFIG (0x40)
    bad = bytearray(good)
    bad[12:16] = struct.pack("<f", -1.0)
    done = answers(wire.config_frames(bytes(bad), proto["config_piece_words"]), 40)
    assert [a[2] for a in done[:-1]] == [(0, wire.TYPES["CONFIG"])] * (len(pieces) - 1)
    assert done[-1][2] == (0x40, wire.TYPES["CONFIG"])
    meas = wire.pack_f32([0.0] * (1 + 2 * pkg.n + 5 * pkg.m))
    refused = _raw(firmware, wire.encode(wire.TYPES["MEASUREMENT"], 60, meas), 0.1)
    assert [struct.unpack("<II", f.payload) for f in refused] == [(1, wire.TYPES["MEASUREMENT"])]
    # the last piece once more (its ACK lost): the same status, nothing else changes
    again = answers([wire.config_frames(bytes(bad), proto["config_piece_words"])[-1]], 70)
    assert again == [(wire.TYPES["ACK"], 70, (0x40, wire.TYPES["CONFIG"]))]
    remote.configure(sc.configs["rv"])  # every piece in order: configured
    x_d, xd, xdd = sc.trajectory(0.0)
    p = pkg.plant
    tau, flags = remote.step(0.0, sc.q0, sc.q_dot0, p.fk(sc.q0), p.jacobian(sc.q0) @ sc.q_dot0,
                             x_d, xd, xdd)
    assert flags == 0 and np.abs(tau).max() > 0


def test_overlong_frame_is_dropped_and_counted(firmware, pkg):
    junk = b"\x01" * (pkg.manifest["protocol"]["max_payload"] * 3)
    _raw(firmware, junk + b"\x00", 0.1)
    remote = RemoteController(pkg, FdTransport(firmware.fd))
    assert remote.stats()["rx_overflows"] == 1


def test_watchdog_gives_safe_torque_and_a_flag(firmware, pkg):
    sc = load_scenario(PAPER, pkg)
    remote = RemoteController(pkg, FdTransport(firmware.fd))
    remote.hello()
    remote.configure(sc.configs["rv"])
    x_d, xd, xdd = sc.trajectory(0.0)
    p = pkg.plant
    tau, flags = remote.step(0.0, sc.q0, sc.q_dot0, p.fk(sc.q0), p.jacobian(sc.q0) @ sc.q_dot0,
                             x_d, xd, xdd)
    assert flags == 0 and np.abs(tau).max() > 0
    frames = _raw(firmware, b"", 0.2)  # silence: 4 periods of 5 ms pass many times over
    cmds = [f for f in frames if f.type == wire.TYPES["COMMAND"]]
    assert len(cmds) == 1  # once per outage
    vals = struct.unpack("<3fIf", cmds[0].payload)
    assert vals[:3] == (0.0, 0.0, 0.0) and vals[3] & 0x80
    assert remote.stats()["watchdog_trips"] == 1
    # stepping resumes, the flag shows once more and stays latched
    _, flags = remote.step(0.005, sc.q0, sc.q_dot0, p.fk(sc.q0),
                           p.jacobian(sc.q0) @ sc.q_dot0, x_d, xd, xdd)
    assert flags & 0x80


def test_wrong_robot_firmware_is_refused(tmp_path):
    other = load_package(ROOT / "generated" / "scara4")
    fw = hostfw.start(other, 0.005)
    try:
        remote = RemoteController(load_package(PKG), FdTransport(fw.fd))
        with pytest.raises(LinkError, match="another robot"):
            remote.hello()
    finally:
        fw.stop()


def test_hil_command_over_a_pty_serial_port(pkg, runs, tmp_path):
    """CI's HIL path: pyserial on a pty whose other end is the host firmware in real-time
    mode (the step runs on its Ts tick, as on the board), the runner paced at Ts. The
    runner waits for each command before it integrates, so the loop is the float SIL
    loop: same numbers, only later in wall time."""
    fw = hostfw.start(pkg, 0.005, realtime=True, give_port=True)
    try:
        res = CliRunner().invoke(main, ["hil", "--robot", str(PKG), "--port", fw.port,
                                        "--duration", "0.3", "-q", "--out", str(tmp_path / "h")])
    finally:
        fw.stop()
    assert res.exit_code == 0, res.output
    s, log = _load(tmp_path / "h")
    assert s["mode"] == "hil" and s["steps"] == 60
    assert 0.25 < s["wall_time"] < 3.0  # paced at Ts: about 0.3 s of real time
    _, sil = _load(runs["sil"])
    np.testing.assert_array_equal(log["tau"], sil["tau"][:60])


def test_hil_missing_port_is_a_clear_error(tmp_path):
    res = CliRunner().invoke(main, ["hil", "--robot", str(PKG), "--port", "/dev/ttyNOPE9",
                                    "-q", "--out", str(tmp_path / "h")])
    assert res.exit_code == 2 and "no serial port /dev/ttyNOPE9" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "h").exists()


def test_hil_no_answer_is_a_clear_error(tmp_path):
    master, slave = os.openpty()  # a port with nobody behind it
    try:
        res = CliRunner().invoke(main, ["hil", "--robot", str(PKG), "--port",
                                        os.ttyname(slave), "--timeout", "0.01", "-q",
                                        "--out", str(tmp_path / "h")])
    finally:
        os.close(master)
        os.close(slave)
    assert res.exit_code == 1 and "no answer to HELLO" in res.output
    assert not (tmp_path / "h").exists()


def test_bad_inject_option_is_a_clear_error(tmp_path):
    res = CliRunner().invoke(main, ["pil", "--robot", str(PKG), "--inject", "explode=0.1",
                                    "-q", "--out", str(tmp_path / "p")])
    assert res.exit_code == 2 and "--inject" in res.output


def test_firmware_of_another_protocol_version_is_named(tmp_path):
    """A peer that NACKs our version (as a v2 firmware would): the message says to
    rebuild and flash, and hil exits 2 without writing a run."""
    import threading

    master, slave = os.openpty()
    stop = threading.Event()

    def peer():
        d = wire.Deframer()
        while not stop.is_set():
            for chunk in d.feed(FdTransport(master).read(0.05)):
                f = wire.decode(chunk)
                os.write(master, wire.encode(wire.TYPES["NACK"], f.seq, struct.pack("<II", 4, 1)))

    th = threading.Thread(target=peer, daemon=True)
    th.start()
    try:
        res = CliRunner().invoke(main, ["hil", "--robot", str(PKG), "--port", os.ttyname(slave),
                                        "-q", "--out", str(tmp_path / "h")])
    finally:
        stop.set()
        th.join()
        os.close(master)
        os.close(slave)
    assert res.exit_code == 2 and "another protocol version" in res.output
    assert not (tmp_path / "h").exists()


def test_hil_refuses_a_baud_rate_too_slow_for_the_period(tmp_path):
    """At 115200 baud one 5 ms period of planar3 needs 98 octets out and 100 back
    (8.5 and 8.7 ms): refused before the port is opened, naming the rate that fits."""
    res = CliRunner().invoke(main, ["hil", "--robot", str(PKG), "--port", "/dev/nonexistent",
                                    "--baud", "115200", "-q", "--out", str(tmp_path / "r")])
    assert res.exit_code == 2, res.output
    assert "98 octets" in res.output and "100 octets" in res.output
    assert "--baud 460800" in res.output and "BAUD=460800" in res.output
    assert not (tmp_path / "r").exists()


def test_link_budget_of_the_default_baud_fits_every_shipped_package():
    from contract.manifest import LINK_SHARE, link_budget

    for name in ("planar3", "scara4", "puma560"):
        man = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
        n, m = man["n"], len(man["task"])
        b = link_budget(n, m, len(man["a_d"]), len(man["a_k"]), 0.005,
                        man["protocol"]["default_baud"])
        assert b["fits"] and max(b["utilisation"].values()) <= LINK_SHARE, (name, b)
        slower = link_budget(n, m, len(man["a_d"]), len(man["a_k"]), 0.005,
                             man["protocol"]["default_baud"] // 2)
        assert not slower["fits"] or man["protocol"]["default_baud"] == 115200, name


def test_a_boards_own_timing_is_in_the_summary(runs):
    """The host firmware's STATS, as a board's would be read (remote.firmware_time): its
    ticks are nanoseconds; the step is part of the period; every period of the run is
    counted (the first has no predecessor), and their share of Ts is what the ticks say."""
    s, _ = _load(runs["pil"])
    ft, counts = s["link"]["firmware_time"], s["link"]["firmware_counts"]
    assert ft["tick_hz"] == counts["tick_hz"] == 1_000_000_000
    assert ft["periods"] == counts["steps"] - 1
    assert 0 < ft["step_ticks_mean"] <= ft["period_ticks_mean"] <= ft["period_ticks_max"]
    assert ft["share_of_period_mean"] == pytest.approx(
        ft["period_ticks_mean"] / 1e9 / s["ts"])


def test_run_summary_reports_link_utilisation(runs):
    s, _ = _load(runs["pil"])
    budget = s["link"]["budget"]
    assert budget["octets_per_period"] == {"to_firmware": 98, "from_firmware": 100}
    assert 0 < budget["utilisation"]["to_firmware"] < 0.8


def test_on_target_trajectory_and_telemetry_in_pieces(runs, tmp_path):
    """LINK: the firmware computes the reference (MEASUREMENT shrinks from 98 to 62
    octets) and sends the estimates of every 5th period in 5 pieces over the periods
    from it; the run tracks the float SIL run to float rounding (the reference is
    computed in float on the target), and the logged estimates are the snapshot's from
    the period its last piece arrives, held until the next."""
    out = tmp_path / "k5"
    res = CliRunner().invoke(main, ["pil", "--robot", str(PKG), "-q", "--out", str(out),
                                    "--telemetry-every", "5", "--on-target-trajectory"])
    assert res.exit_code == 0, res.output
    (_, a), (s, b) = _load(runs["sil"]), _load(out)
    assert s["steps"] == 2000
    assert np.abs(a["tau"] - b["tau"]).max() <= 1e-5
    assert np.abs(a["x"] - b["x"]).max() <= 1e-6
    assert np.all(b["a_d_hat"][5:9] == b["a_d_hat"][4])
    # the snapshot of period k is whole at k + 4 (the initial estimates before that)
    np.testing.assert_allclose(b["a_d_hat"][4::5], a["a_d_hat"][0::5], rtol=1e-5, atol=1e-9)
    from hil_runner.scenario import load_scenario

    a_d0 = load_scenario(ROOT / "scenarios" / "paper.yaml", load_package(PKG)).configs[
        "rv"].a_d0
    np.testing.assert_allclose(b["a_d_hat"][:4], np.broadcast_to(a_d0, (4, len(a_d0))),
                               rtol=1e-6)
    budget = s["link"]["budget"]
    assert budget["octets_per_period"]["to_firmware"] == 62
    # a piece of 3 of the 15 values a period, not all 15 every 5th
    assert budget["octets_per_period"]["from_firmware"] < 100
    # five equal pieces: every period carries the same, the worst is the mean
    assert budget["mean_utilisation"]["from_firmware"] == pytest.approx(
        budget["utilisation"]["from_firmware"])


@pytest.mark.parametrize("every", [1, 2, 4, 5, 7, 15, 16, 1000])
def test_telemetry_pieces_cover_every_value_once_as_the_budget_counts(every):
    """The pieces the runner expects and the budget counts (contract.manifest.
    telemetry_piece, as firmware.c sends them): over ``every`` steps every value goes out
    exactly once, the largest piece is the budget's worst period and their mean its mean."""
    from contract.manifest import encoded_octets, link_budget, telemetry_piece

    n, m, p, nk = 3, 3, 9, 3
    values = p + nk + n
    pieces = [telemetry_piece(values, every, k) for k in range(every)]
    covered = [i for first, last in pieces for i in range(first, last)]
    assert covered == list(range(values))
    b = link_budget(n, m, p, nk, 0.005, 460800, every)
    command = encoded_octets(4 * (n + 2))
    sizes = [last - first for first, last in pieces if last > first]
    assert b["octets_per_period"]["from_firmware"] == command + encoded_octets(4 * max(sizes))
    mean = command + sum(encoded_octets(4 * c) for c in sizes) / every
    assert b["mean_utilisation"]["from_firmware"] == pytest.approx(mean * 10 / 460800 / 0.005)


def test_link_settings_out_of_range_are_refused(pkg):
    from hil_runner.scenario import Circle

    fw = hostfw.start(pkg, 0.005)
    try:
        bad = Circle(axes=(0, 7), center=(0.0, 0.0), radius=0.01, omega=1.0, hold={}, m=3)
        remote = RemoteController(pkg, FdTransport(fw.fd), timeout=0.05, trajectory=bad)
        remote.hello()
        with pytest.raises(LinkError, match="refused LINK"):
            remote.link()
    finally:
        fw.stop()


@pytest.mark.parametrize(("robot", "scenario", "warned"), [
    ("puma560", "puma560-circle", True),  # 1 kHz: its frames need 3 Mbaud, it runs 460800
    ("planar3", "paper", False),
])
def test_pil_refuses_a_link_that_would_not_keep_up_unless_told(tmp_path, robot, scenario,
                                                               warned):
    """Lock-step over a pty hides a link too slow for the period: pil refuses it up front,
    naming the rate that would do, and runs it with --allow-overrun, warning."""
    args = ["pil", "--robot", str(ROOT / "generated" / robot), "--scenario",
            str(ROOT / "scenarios" / f"{scenario}.yaml"), "--duration", "0.05", "-q",
            "--figures", "none"]
    res = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "refused")])
    assert res.exit_code == (2 if warned else 0), res.output
    assert ("--allow-overrun" in res.output) is warned, res.output
    assert (tmp_path / "refused").exists() is not warned  # refused before any work
    res = CliRunner().invoke(main, [*args, "--allow-overrun", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["link"]["budget"]["fits"] is not warned
    said = "on a board the link would not keep up" in res.output
    assert said is warned, res.output
    if warned:
        assert f"{summary['link']['budget']['least_standard_baud']} baud would" in res.output
