"""Nothing a user made is lost: output folders carry a marker of what hil-run wrote,
--force replaces only a folder of the same kind holding nothing else and never an
input, one output is written by one process at a time, and a killed write is cleaned
up or put back by the next run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

from click.testing import CliRunner
from conftest import ROOT

from hil_runner.cli import main

PLANAR3 = ROOT / "generated" / "planar3"
PAPER = ROOT / "scenarios" / "paper.yaml"
BASE = ["--robot", str(PLANAR3), "--scenario", str(PAPER)]


def _hil(*args) -> tuple[int, str]:
    r = CliRunner().invoke(main, [*map(str, args)])
    return r.exit_code, r.output


def _sil(out, *extra) -> tuple[int, str]:
    return _hil("sil", *BASE, "--duration", "0.2", "--out", out, "-q", *extra)


def _tree(folder) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_two_runs_with_one_out_at_once_lose_nothing(tmp_path):
    """Two runs with one --out: while one holds the folder's lock the other is refused
    (exit 2, naming the other process) before any work; the folder is one complete run.
    The first is held (SIGSTOP) once its lock exists, so the second meets it whatever
    the machine's load."""
    out = tmp_path / "same"
    cmd = [sys.executable, "-m", "hil_runner.cli", "sil", *BASE, "--duration", "3", "--out",
           str(out), "-q"]
    first = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    lock, deadline = tmp_path / ".same.lock" / "pid", time.monotonic() + 300
    while not (lock.is_file() and lock.read_text().strip()) and first.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.01)
    assert first.poll() is None, first.communicate()
    first.send_signal(signal.SIGSTOP)
    try:
        second = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    finally:
        first.send_signal(signal.SIGCONT)
    results = [(first.wait(timeout=300), first.communicate()),
               (second.returncode, (second.stdout, second.stderr))]
    codes = [code for code, _ in results]
    assert codes == [0, 2], results
    refused = next(err for code, (_, err) in results if code == 2)
    assert "being written by another hil-run" in refused
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 600
    marker = json.loads((out / ".hil-run").read_text())
    assert marker["kind"] == "run" and "log.npz" in marker["files"]
    assert not list(tmp_path.glob(".same.*"))  # no lock, no hidden folder left


def test_force_never_deletes_what_hil_run_did_not_write(tmp_path):
    """A folder of the user's own (a thesis, a summary.json copied from a run) and a run
    folder the user added a file to are both refused, even with --force."""
    ok, run = _sil(tmp_path / "run")
    assert ok == 0, run
    thesis = tmp_path / "thesis"
    (thesis / "chapters").mkdir(parents=True)
    (thesis / "thesis.tex").write_text("\\chapter{Results}")
    (thesis / "chapters" / "one.tex").write_text("...")
    (thesis / "summary.json").write_bytes((tmp_path / "run" / "summary.json").read_bytes())
    before = _tree(thesis)
    code, text = _sil(thesis, "--force")
    assert code == 2 and "no .hil-run marker" in text, text
    assert _tree(thesis) == before
    (tmp_path / "run" / "notes.md").write_text("my notes on this run")
    before = _tree(tmp_path / "run")
    code, text = _sil(tmp_path / "run", "--force")
    assert code == 2 and "did not write (notes.md)" in text, text
    assert _tree(tmp_path / "run") == before
    (tmp_path / "run" / "notes.md").unlink()
    code, text = _sil(tmp_path / "run", "--force")  # ours again: replaced
    assert code == 0, text


def test_force_replaces_only_a_folder_of_the_same_kind_and_never_an_input(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for folder in (a, b):
        code, text = _sil(folder)
        assert code == 0, text
    before = _tree(a)
    code, text = _hil("compare", a, b, "--out", a, "--force")
    assert code == 2 and "one of this command's inputs" in text, text
    assert _tree(a) == before
    code, text = _hil("sweep", *BASE, "--controller", "rv", "--samples", "1", "--duration",
                      "0.2", "--workers", "1", "--out", a, "--force", "-q")
    assert code == 2 and "holds a run, not a sweep" in text, text
    assert _tree(a) == before
    sweep = tmp_path / "sweep"
    code, text = _hil("sweep", *BASE, "--controller", "rv", "--samples", "1", "--duration",
                      "0.2", "--workers", "1", "--out", sweep, "-q")
    assert code == 0, text
    code, text = _sil(sweep, "--force")
    assert code == 2 and "holds a sweep, not a run" in text, text
    code, text = _hil("compare", a, b, "--out", tmp_path / "cmp")
    assert code == 0, text
    code, text = _hil("compare", a, b, "--out", tmp_path / "cmp", "--force")
    assert code == 0, text


def test_export_config_never_replaces_a_hand_written_config(tmp_path):
    args = ["export-config", "--robot", PLANAR3, "--scenario", PAPER, "--out", tmp_path]
    code, text = _hil(*args)
    assert code == 0, text
    code, text = _hil(*args, "--force")  # its own files: replaced
    assert code == 0, text
    mine = tmp_path / "planar3_config.c"
    mine.write_text("/* my tuned config, by hand */\n")
    code, text = _hil(*args, "--force")
    assert code == 2 and "not written by hil-run export-config" in text, text
    assert mine.read_text() == "/* my tuned config, by hand */\n"


def test_what_a_killed_write_left_is_cleaned_up_or_put_back(tmp_path):
    """A kill during a --force rewrite leaves a hidden new folder, or the earlier run
    moved aside with none in its place: the next run removes the one, puts back the
    other, and says so; a lock of a dead process is taken over."""
    out = tmp_path / "r"
    code, text = _sil(out)
    assert code == 0, text
    earlier = _tree(out)
    (tmp_path / ".r.new-abc123").mkdir()
    (tmp_path / ".r.new-abc123" / "log.npz").write_bytes(b"x" * 1000)
    os.rename(out, tmp_path / ".r.old-def456")  # killed between the two renames
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    (tmp_path / ".r.lock").mkdir()
    (tmp_path / ".r.lock" / "pid").write_text(dead)
    code, text = _sil(out)  # out is back, so without --force it is refused
    assert code == 2 and "holds an earlier run" in text, text
    assert "removed" in text and ".r.new-abc123" in text and "put back" in text, text
    assert _tree(out) == earlier
    assert not list(tmp_path.glob(".r.*"))


def test_a_signal_while_the_folder_is_written_is_in_its_summary(tmp_path, monkeypatch):
    """SIGINT during the write: the folder is written whole, the process exits 130, and
    summary.json says so too (it said exit code 0 before)."""
    import signal

    from hil_runner.report import figures

    real = figures.figures

    def interrupted(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # deferred until the folder is written
        return real(*args, **kwargs)

    monkeypatch.setattr(figures, "figures", interrupted)
    code, text = _sil(tmp_path / "r")
    assert code == 130, text
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["interrupted"] == {"interrupted": True, "exit_code": 130,
                                "reason": "interrupted while writing (the run folder is "
                                          "complete)"}
    assert (tmp_path / "r" / "log.npz").is_file()


def test_a_figure_that_fails_is_a_warning_and_the_run_is_written(tmp_path, monkeypatch):
    from hil_runner.report import figures

    def broken(runs, out):
        (out / "fig4_tracking.png").write_bytes(b"half")
        raise ValueError("a plotting library's refusal")

    monkeypatch.setattr(figures, "figures", broken)
    code, text = _sil(tmp_path / "run")
    assert code == 0 and "warning: the figures could not be drawn" in text, text
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["figures"] == [] and "refusal" in summary["figure_error"]
    assert (tmp_path / "run" / "log.npz").is_file() and summary["steps"] == 40
    assert not list((tmp_path / "run").glob("*.png"))
