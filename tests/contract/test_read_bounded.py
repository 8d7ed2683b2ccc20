"""Files that are not regular files, or endless, are refused at once: a spec, a URDF, a
scenario or a manifest that is a FIFO (would block) or a link to /dev/zero or
/dev/urandom (would be read until memory runs out)."""

from __future__ import annotations

import os

import pytest
from click.testing import CliRunner
from conftest import ROOT

from contract.located import InputError, read_bounded


@pytest.fixture
def odd_files(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    zero, rand = tmp_path / "zero.yaml", tmp_path / "rand.urdf"
    zero.symlink_to("/dev/zero")
    rand.symlink_to("/dev/urandom")
    return [fifo, zero, rand]


def test_not_regular_files_and_too_large_ones_are_refused(odd_files, tmp_path):
    for path in odd_files:
        with pytest.raises(InputError, match="not a regular file"):
            read_bounded(path, 1 << 20, "spec")
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * 2001)
    with pytest.raises(InputError, match="more than 2000 bytes"):
        read_bounded(big, 2000, "spec")
    assert read_bounded(big, 2001, "spec") == b"#" * 2001


def test_every_loader_refuses_them_with_exit_2(odd_files, tmp_path):
    from generator.cli import main as codegen
    from hil_runner.cli import main as hil_run

    for path in odd_files:
        r = CliRunner().invoke(codegen, [str(path), "--out", str(tmp_path / "out")])
        assert r.exit_code == 2 and "not a regular file" in r.output, r.output
    r = CliRunner().invoke(hil_run, ["sil", "--robot", str(ROOT / "generated" / "planar3"),
                                     "--scenario", str(odd_files[0]), "--out",
                                     str(tmp_path / "run")])
    assert r.exit_code == 2 and "not a regular file" in r.output, r.output
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "manifest.json").symlink_to("/dev/zero")
    r = CliRunner().invoke(hil_run, ["sil", "--robot", str(pkg), "--out", str(tmp_path / "r")])
    assert r.exit_code == 2 and "not a regular file" in r.output, r.output
    assert not (tmp_path / "out").exists() and not (tmp_path / "run").exists()
