"""contract.atomic: a folder appears complete or not at all, and never over a user's."""

from __future__ import annotations

import os

import pytest

from contract import atomic
from contract.atomic import OutputError, write_dir, write_files


def _ours(path):
    return (path / "MINE").is_file()


def _listing(d):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def test_writes_then_replaces_an_owned_folder(tmp_path):
    out = tmp_path / "out"
    write_files(out, {"MINE": b"", "a/b.txt": b"1"}, _ours, "ours")
    write_files(out, {"MINE": b"", "c.txt": b"2"}, _ours, "ours")
    assert _listing(out) == ["MINE", "c.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing hidden left


def test_refuses_a_folder_it_did_not_make(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("precious")
    with pytest.raises(OutputError, match="refusing to overwrite"):
        write_files(out, {"MINE": b""}, _ours, "ours")
    assert (out / "notes.txt").read_text() == "precious"
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError):
        write_files(tmp_path / "file", {"MINE": b""}, _ours, "ours")


def test_a_failing_fill_leaves_the_old_folder_and_no_temp(tmp_path):
    out = tmp_path / "out"
    write_files(out, {"MINE": b"", "old.txt": b"old"}, _ours, "ours")

    def fill(tmp):
        (tmp / "half.txt").write_text("half")
        raise KeyboardInterrupt  # an interrupt in the middle of writing

    with pytest.raises(KeyboardInterrupt):
        write_dir(out, fill, _ours, "ours")
    assert _listing(out) == ["MINE", "old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_failed_final_rename_rolls_back(tmp_path, monkeypatch):
    """The old folder is moved aside before the new one moves in; if that second rename
    fails, the old one must come back (it used to stay hidden in .out.old-*)."""
    out = tmp_path / "out"
    write_files(out, {"MINE": b"", "old.txt": b"old"}, _ours, "ours")
    real = os.rename
    calls = []

    def flaky(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:  # tmp -> out
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "rename", flaky)
    with pytest.raises(OSError):
        write_files(out, {"MINE": b"", "new.txt": b"new"}, _ours, "ours")
    monkeypatch.setattr(atomic.os, "rename", real)
    assert _listing(out) == ["MINE", "old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_unwritable_parent_is_a_clear_error(tmp_path):
    if os.geteuid() == 0:
        parent = tmp_path / "file-not-dir"
        parent.write_text("x")
        target = parent / "out"
    else:
        parent = tmp_path / "ro"
        parent.mkdir()
        parent.chmod(0o500)
        target = parent / "out"
    with pytest.raises(OutputError, match="cannot write into"):
        write_files(target, {"MINE": b""}, _ours, "ours")


def test_an_out_under_a_file_says_which_is_the_file(tmp_path):
    """--out a/b where a is a file: "cannot write into a: File exists" said nothing of
    why; now the file is named (codegen's write, and hil-run's lock before a run)."""
    from hil_runner.package import RunnerError
    from hil_runner.report.output import lock

    f = tmp_path / "afile"
    f.write_text("mine\n")
    with pytest.raises(OutputError, match=f"{f} is a file, not a folder"):
        write_dir(f / "pkg", lambda d: None, lambda d: True, "a package")
    with pytest.raises(RunnerError, match=f"{f} is a file, not a folder"):
        lock(f / "deeper" / "run")
    assert f.read_text() == "mine\n"
