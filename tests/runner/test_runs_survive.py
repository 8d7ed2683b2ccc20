"""Runs never lose their results: one test per way a run used to lose its work (each
failed on the code before this suite was written): non-finite states, signals, a dead
firmware, lossy links, long runs, full or foreign output folders, damaged inputs."""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT, blow_up_scenario

from hil_runner.cli import main
from hil_runner.link import protocol as wire
from hil_runner.link.remote import RemoteController
from hil_runner.link.transports import LinkError
from hil_runner.package import load_package

PKG = str(ROOT / "generated" / "planar3")
PAPER = (ROOT / "scenarios" / "paper.yaml").read_text()
HIL_RUN = [sys.executable, "-c", "from hil_runner.cli import main; main()"]


def _scenario(tmp_path, old: str = "", new: str = "", name: str = "s.yaml"):
    path = tmp_path / name
    path.write_text(PAPER.replace(old, new, 1) if old else PAPER)
    return str(path)


def _invoke(*args):
    return CliRunner().invoke(main, [*args, "--robot", PKG, "-q"])


def _summary(out):
    text = (out / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text  # strict JSON
    return json.loads(text)


def _no_hidden(parent):
    hidden = [p.name for p in parent.iterdir() if p.name.startswith(".")]
    assert not hidden, hidden


@pytest.mark.parametrize("mode", ["sil", "pil"])
def test_non_finite_state_is_written_as_diverged(tmp_path, mode):
    """K = 1e6 without torque limits makes the plant blow up in one period: the run
    used to crash writing NaN to JSON."""
    out = tmp_path / "run"
    res = _invoke(mode, "--scenario", str(blow_up_scenario(tmp_path)), "--out", str(out))
    assert res.exit_code == 0, res.output
    s = _summary(out)
    div = s["diverged"]
    assert div["diverged"] and "non-finite" in div["reason"], div
    last = div["last_finite_state"]
    assert np.all(np.isfinite(last["q"])) and np.all(np.isfinite(last["q_dot"]))
    with np.load(out / "log.npz") as log:
        assert all(np.all(np.isfinite(log[k])) for k in log.files)
        assert log["t"][-1] == pytest.approx(last["t"])
    _no_hidden(tmp_path)


def test_a_heavy_payload_without_limits_is_written(tmp_path):
    out = tmp_path / "run"
    heavy = _scenario(tmp_path, "stop:\n", "plant: {payload: 1.0e5}\nstop:\n")
    res = _invoke("sil", "--scenario", heavy, "--out", str(out))
    assert res.exit_code == 0, res.output
    s = _summary(out)
    assert s["diverged"]["diverged"]
    # and it was said before the run why it would: gravity beyond the torque limits
    assert "warning" in res.output and "cannot be held" in res.output
    assert any("gravity alone needs" in w for w in s["warnings"])


def test_a_start_far_from_the_path_is_not_a_divergence_at_t0(tmp_path):
    """The stop bound measures growth from t = 0: a 0.12 m initial offset used to be
    'DIVERGED at t = 0.000 s' under a 0.1 m bound."""
    out = tmp_path / "run"
    res = _invoke("sil", "--controller", "baseline", "--duration", "2", "--scenario",
                  _scenario(tmp_path, "  q: ik", "  q: [1.9, -1.69170, 2.01694]"),
                  "--out", str(out))
    assert res.exit_code == 0, res.output
    s = _summary(out)
    assert s["per_second"][0]["position_error"] > 0.02
    with np.load(out / "log.npz") as log:
        e0 = np.linalg.norm(log["x"][0, :2] - log["x_d"][0, :2])
    assert e0 > 0.1  # the offset is larger than stop.position_error
    assert not s["diverged"]["diverged"], s["diverged"]


def test_duration_longer_than_the_scenario_is_summarised_in_full(tmp_path):
    out = tmp_path / "run"
    res = _invoke("sil", "--duration", "30", "--out", str(out))
    assert res.exit_code == 0, res.output
    s = _summary(out)
    assert s["duration"] == 30.0 and s["simulated"] == pytest.approx(30.0)
    assert [p["t"] for p in s["per_second"]] == list(range(1, 31))
    assert len(s["windows"]) == 10 and s["windows"][-1]["to"] == 30
    tables = (out / "tables.md").read_text()
    assert "by window" in tables and "| 27-30 |" in tables


def test_long_runs_keep_a_decimated_log_with_the_full_rate_ends(tmp_path):
    """Past LONG_RUN_STEPS the log keeps 10 rows per second in the middle, every step of
    the first and last 10 s; means and fault counts still cover every step."""
    from hil_runner.loop.record import LONG_RUN_STEPS

    seconds = LONG_RUN_STEPS * 0.005 + 100
    out = tmp_path / "run"
    res = _invoke("sil", "--duration", f"{seconds:g}", "--out", str(out))
    assert res.exit_code == 0, res.output
    s = _summary(out)
    assert s["steps"] == round(seconds / 0.005) and s["log_stride"] == 20
    with np.load(out / "log.npz") as log:
        step, t = log["step"], log["t"]
        assert np.all(np.diff(step) > 0)
        assert np.all(np.diff(step[:2000]) == 1) and np.all(np.diff(step[-2000:]) == 1)
        assert len(t) < s["steps"] / 10
        np.testing.assert_allclose(t, step * 0.005)
    assert len(s["per_second"]) == int(seconds)


def _default_sigint() -> None:
    """The child starts as from a terminal: a suite launched in the background (a CI
    runner, `make test &`) hands its children SIGINT ignored, and Python then installs
    no KeyboardInterrupt handler, so a Ctrl-C test would test nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


COMPILERS = {"cc", "gcc", "cc1", "as", "ld", "collect2"}


def _children(proc) -> list[tuple[str, str]]:
    listed = subprocess.run(["pgrep", "-l", "-P", str(proc.pid)], capture_output=True,
                            text=True).stdout.split("\n")
    return [(ln.split()[0], ln.split()[1]) for ln in listed if ln.strip()]


def _firmware_answering(proc, writes: int = 200, limit: float = 180.0) -> int:
    """The pid of the host firmware under ``proc`` once it has written ``writes`` times
    (HELLO and CONFIG are two: the rest are steps' answers), read from the kernel's own
    count of its write calls; the limit is for a run that never gets there."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline and proc.poll() is None:
        for pid, name in _children(proc):
            if "firmwar" not in name:  # <robot>_firmware_<digest>, cut to 15 characters
                continue
            try:
                io = dict(line.split(": ") for line in
                          Path(f"/proc/{pid}/io").read_text().splitlines())
            except OSError:  # it ended between the listing and the read
                continue
            if int(io["syscw"]) >= writes:
                return int(pid)
        time.sleep(0.05)
    pytest.fail(f"the host firmware did not answer {writes} frames within {limit:g} s "
                f"(the run {'ended' if proc.poll() is not None else 'is still building?'})")


def _wait_for_progress(proc) -> None:
    """Until the run says on stderr (a pipe: a line each tenth) that it has done a
    tenth of its steps: it is stepping, whatever the machine's load."""
    said = []
    for line in proc.stderr:
        said.append(line)
        if "10 % (" in line:
            return
    pytest.fail(f"the run ended before a tenth of it (exit {proc.wait()}): {''.join(said)}")


RUN_SECONDS = 20000  # several seconds of C loop even on an idle machine


def _popen_run(tmp_path, out, *extra):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([*HIL_RUN, "sil", "--robot", PKG, "--duration", str(RUN_SECONDS),
                             "--figures", "none",
                             "--out", str(out), *extra], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_writes_what_was_simulated(tmp_path, sig, code):
    """SIGINT used to discard the run and exit 1; SIGTERM while writing left a hidden
    .NAME.new-* folder."""
    out = tmp_path / "run"
    proc = _popen_run(tmp_path, out)
    _wait_for_progress(proc)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, (stdout, stderr)
    s = _summary(out)
    assert s["interrupted"]["interrupted"] and s["interrupted"]["exit_code"] == code
    assert 0 < s["simulated"] < RUN_SECONDS and s["steps"] > 0
    assert "INTERRUPTED" in stdout and "Traceback" not in stderr
    _no_hidden(tmp_path)


def test_fail_on_diverge_gives_its_own_exit_code(tmp_path):
    literal = str(ROOT / "scenarios" / "paper-literal.yaml")
    res = _invoke("sil", "--scenario", literal, "--out", str(tmp_path / "a"))
    assert res.exit_code == 0
    res = _invoke("sil", "--scenario", literal, "--fail-on-diverge", "--out", str(tmp_path / "b"))
    assert res.exit_code == 3 and (tmp_path / "b" / "summary.json").is_file()


def test_an_unwritable_or_full_out_is_refused_before_the_run(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    res = _invoke("sil", "--out", str(blocker / "run"))
    assert res.exit_code == 2 and "cannot write into" in res.output, res.output
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 10**6, 10**6))
    from hil_runner import runs

    def ran(*args, **kwargs):  # refused up front: nothing is built or run
        raise AssertionError("the run was started")

    monkeypatch.setattr(runs, "run", ran)
    monkeypatch.setattr(runs, "controller", ran)
    res = _invoke("sil", "--out", str(tmp_path / "run"))
    assert res.exit_code == 2 and "MiB free" in res.output, (res.output, res.exception)


def test_three_first_runs_at_once_share_one_build(tmp_path):
    """Three runs with an empty build/ used to race on *.so.tmp and one crashed."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([*HIL_RUN, "sil", "--robot", PKG, "--duration", "0.5", "-q",
                               "--out", f"runs/r{i}"], cwd=tmp_path, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(3)]
    results = [p.communicate(timeout=300) + (p.returncode,) for p in procs]
    assert all(rc == 0 for _, _, rc in results), results
    assert not list((tmp_path / "build").glob("*.tmp"))


@pytest.fixture(scope="module")
def one_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "run"
    assert _invoke("sil", "--duration", "2", "--out", str(out)).exit_code == 0
    return out


@pytest.mark.parametrize("damage", ["truncated-log", "no-log", "summary-list", "summary-keys",
                                    "summary-rows", "log-fields", "summary-binary"])
def test_compare_on_damaged_runs_gives_located_errors(tmp_path, one_run, damage):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(one_run, run)
    log, summary = run / "log.npz", run / "summary.json"
    if damage == "truncated-log":
        log.write_bytes(log.read_bytes()[:200])
    elif damage == "no-log":
        log.unlink()
    elif damage == "summary-list":
        summary.write_text("[1, 2]")
    elif damage == "summary-keys":
        s = json.loads(summary.read_text())
        del s["task"]
        summary.write_text(json.dumps(s))
    elif damage == "summary-rows":
        s = json.loads(summary.read_text())
        s["per_second"][0] = {"t": "one"}
        summary.write_text(json.dumps(s))
    elif damage == "log-fields":
        with np.load(log) as d:
            arrays = {k: d[k] for k in d.files if k != "x_d"}
        np.savez(log, **arrays)
    else:
        summary.write_bytes(b"\x89PNG\x00\xff")
    res = CliRunner().invoke(main, ["compare", str(run), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 2, res.output
    assert str(run) in res.output and "rerun" in res.output, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert not (tmp_path / "cmp").exists()


class _FakePort:
    """A transport whose answers are whatever ``write`` put into ``out``."""

    def __init__(self):
        self.out = b""

    def read(self, timeout):
        data, self.out = self.out, b""
        if not data:
            time.sleep(min(timeout, 0.001))
        return data

    def close(self):
        pass


class _Echo(_FakePort):
    """A loopback serial port: everything written comes back."""

    def write(self, data):
        self.out += data


def test_an_echo_port_is_named_not_crashed():
    remote = RemoteController(load_package(PKG), _Echo(), timeout=0.005, retries=3)
    with pytest.raises(LinkError, match="loopback or echo"):
        remote.hello()


class _Alternating(_FakePort):
    """A firmware stand-in whose answers to one MEASUREMENT are split: the first try gets
    only COMMAND back, the retry only TELEMETRY (as a wire trace showed)."""

    def __init__(self, pkg):
        super().__init__()
        self.pkg, self.tries = pkg, {}

    def write(self, data):
        for chunk in wire.Deframer().feed(data):
            f = wire.decode(chunk)
            k = self.tries[f.seq] = self.tries.get(f.seq, 0) + 1
            n, p, nk = self.pkg.n, len(self.pkg.a_d_names), len(self.pkg.a_k_names)
            if k == 1:
                self.out += wire.encode(wire.TYPES["COMMAND"], f.seq,
                                     wire.pack_f32([0.5] * n) + struct.pack("<If", 0, 1.0))
            else:
                self.out += wire.encode(wire.TYPES["TELEMETRY"], f.seq,
                                        wire.pack_f32([0.0] * (p + nk + n)))


def test_retries_keep_answers_that_arrived():
    pkg = load_package(PKG)
    remote = RemoteController(pkg, _Alternating(pkg), timeout=0.01, retries=2)
    z = np.zeros(3)
    tau, flags = remote.step(0.0, z, z, z, z, z, z, z)
    np.testing.assert_array_equal(tau, [0.5] * 3)
    assert remote.counts["retries"] == 1


@pytest.mark.parametrize("fault", ["drop", "corrupt"])
def test_pil_completes_at_20_percent_faults_on_every_seed(tmp_path, fault):
    """Used to fail on 5 of 8 seeds with 'no answer ...' although the firmware answered
    (4 seeds here: all four pass by chance with a 2 % probability if that comes back)."""
    for seed in range(4):
        out = tmp_path / f"{fault}{seed}"
        res = _invoke("pil", "--duration", "0.5", "--inject", f"{fault}=0.2", "--seed",
                      str(seed), "--out", str(out))
        assert res.exit_code == 0, (seed, res.output)
        s = _summary(out)
        assert s["steps"] == 100 and not s["interrupted"]["interrupted"]
        assert s["link"]["runner_counts"].get("retries", 0) > 0


def test_a_dead_firmware_writes_what_was_simulated(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "run"
    proc = subprocess.Popen([*HIL_RUN, "pil", "--robot", PKG, "--duration", "600", "-q",
                             "--timeout", "0.01", "--out", str(out)], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # the firmware itself (killing a compiler would test a failed build instead), once
    # the run is stepping: the firmware has answered many frames
    pid = _firmware_answering(proc)
    os.kill(pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 1, (stdout, stderr)
    s = _summary(out)
    assert s["interrupted"]["interrupted"] and s["steps"] > 0, s["interrupted"]
    assert "Traceback" not in stderr
