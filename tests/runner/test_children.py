"""What a run starts dies with it: SIGKILL of hil-run ends its host firmware, its QEMU
and its sweep's workers (they ran on, reparented, for minutes), and a new run removes
the temporary folders a killed one left."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from conftest import ROOT, need_tool

from hil_runner.children import temp_folder

PLANAR3 = ROOT / "generated" / "planar3"
PAPER = ROOT / "scenarios" / "paper.yaml"
HIL_RUN = [sys.executable, "-m", "hil_runner.cli"]


def _descendants(pid: int) -> dict[int, str]:
    rows = [ln.split(None, 2) for ln in subprocess.run(
        ["ps", "-eo", "pid,ppid,comm"], capture_output=True, text=True).stdout.splitlines()[1:]]
    found, frontier = {}, {pid}
    while frontier:
        nxt = {int(p): c for p, pp, c in rows if int(pp) in frontier and int(p) not in found}
        found.update(nxt)
        frontier = set(nxt)
    return found


def _gone(pids, limit: float = 20.0) -> list[int]:
    """The pids still alive after ``limit`` s (a bound for the kernel to deliver the
    signal, not a sleep the test relies on)."""
    deadline = time.monotonic() + limit
    alive = list(pids)
    while alive and time.monotonic() < deadline:
        alive = [p for p in alive if Path(f"/proc/{p}").exists()
                 and "zombie" not in _state(p)]
        time.sleep(0.05)
    return alive


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split("\n")[0]
    except (OSError, IndexError):
        return "zombie"


def _started(cmd: list[str], want: str) -> tuple[subprocess.Popen, dict[int, str]]:
    """The run, once a tenth of it is done (its own progress line), and its children
    whose name holds ``want``."""
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    said = []
    for line in proc.stderr:
        said.append(line)
        if "10 % (" in line:
            break
    kids = {p: c for p, c in _descendants(proc.pid).items() if want in c}
    assert kids, f"no {want} child: {''.join(said)}"
    return proc, kids


def _kill(proc: subprocess.Popen) -> None:
    proc.kill()
    proc.wait(timeout=60)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_pil_run_takes_its_host_firmware_along(tmp_path):
    proc, kids = _started([*HIL_RUN, "pil", "--robot", str(PLANAR3), "--scenario", str(PAPER),
                           "--duration", "60", "--out", str(tmp_path / "r")], "firmwar")
    _kill(proc)
    assert _gone(kids) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_pil_run_on_the_emulated_board_takes_qemu_along(tmp_path):
    need_tool("qemu-system-arm", "the emulated Cortex-M4F board")
    need_tool("arm-none-eabi-gcc", "the Cortex-M4F cross compiler")
    proc, kids = _started([*HIL_RUN, "pil", "--target", "cortex-m4-qemu", "--robot",
                           str(PLANAR3), "--scenario", str(PAPER), "--duration", "30",
                           "--out", str(tmp_path / "r")], "qemu")
    folders = set(Path(tempfile.gettempdir()).glob(f"manipgen-qemu-{proc.pid}-*"))
    assert folders, "the run's QEMU folder is named for it"
    _kill(proc)
    assert _gone(kids) == []
    assert all(f.exists() for f in folders)  # SIGKILL: nothing could clean it ...
    with temp_folder("manipgen-qemu-"):  # ... the next run does
        assert not any(f.exists() for f in folders)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_sweep_takes_its_workers_along(tmp_path):
    proc = subprocess.Popen([*HIL_RUN, "sweep", "--robot", str(PLANAR3), "--scenario",
                             str(PAPER), "--vary", "payload=0:0.3", "--samples", "400",
                             "--duration", "5", "--workers", "2", "-q",
                             "--out", str(tmp_path / "s")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline, workers = time.monotonic() + 180, {}
    while time.monotonic() < deadline and proc.poll() is None and len(workers) < 2:
        workers = {p: c for p, c in _descendants(proc.pid).items() if c.startswith("python")}
        time.sleep(0.05)
    assert len(workers) >= 2, proc.communicate()
    _kill(proc)
    assert _gone(workers) == []


def test_a_folder_of_a_dead_run_is_removed_and_a_live_ones_kept(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    (tmp_path / f"manipgen-qemu-{dead}-abc").mkdir()
    (tmp_path / f"manipgen-qemu-{os.getppid()}-def").mkdir()  # pytest's parent: alive
    (tmp_path / "manipgen-qemu-xyz").mkdir()  # no pid in the name: not ours to judge
    with temp_folder("manipgen-qemu-") as mine:
        names = sorted(p.name for p in tmp_path.iterdir())
        assert Path(mine).name.startswith(f"manipgen-qemu-{os.getpid()}-")
    assert f"manipgen-qemu-{dead}-abc" not in names
    assert f"manipgen-qemu-{os.getppid()}-def" in names and "manipgen-qemu-xyz" in names


def test_sigterm_to_a_sweep_keeping_runs_lists_every_kept_run(tmp_path):
    """SIGTERM to a sweep with --keep-runs: runs/ held 80 finished runs, runs.csv listed
    65, and the workers went on starting runs. Now no run starts after the signal, and
    every run whose folder was kept is a row of the table."""
    import csv
    import json

    out = tmp_path / "s"
    proc = subprocess.Popen([*HIL_RUN, "sweep", "--robot", str(PLANAR3), "--scenario",
                             str(PAPER), "--vary", "payload=0:0.3", "--samples", "300",
                             "--duration", "2", "--workers", "2", "--keep-runs", "-q",
                             "--figures", "none", "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    kept = tmp_path / f".s.runs-{proc.pid}"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None and \
            len([p for p in kept.glob("*") if not p.name.startswith(".")]) < 6:
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(15)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 143, (stdout, stderr)
    with open(out / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    folders = sorted(p.name for p in (out / "runs").iterdir())
    assert len(rows) == len(folders) >= 6
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["completed"] == len(rows) < meta["planned"] == 600
    assert "SIGTERM" in meta["interrupted"]
