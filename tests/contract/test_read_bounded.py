"""Files that are not regular files, or endless, are refused at once: a spec, a URDF, a
scenario or a manifest that is a FIFO (would block) or a link to /dev/zero or
/dev/urandom (would be read until memory runs out)."""

from __future__ import annotations

import os

import pytest
from click.testing import CliRunner
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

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


KINDS = ("fifo", "dev-zero", "dev-urandom", "dev-null", "directory", "dangling", "loop",
         "unreadable", "huge-sparse")


def _make(kind: str, path) -> None:
    if kind == "fifo":
        os.mkfifo(path)
    elif kind.startswith("dev-"):
        path.symlink_to("/dev/" + kind[4:])
    elif kind == "directory":
        path.mkdir()
    elif kind == "dangling":
        path.symlink_to(path.parent / "nowhere")
    elif kind == "loop":
        path.symlink_to(path)
    elif kind == "unreadable":
        path.write_text("name: x\n")
        path.chmod(0)
    else:  # a sparse file far over the limit: stat's size is honest, reading is not
        with path.open("wb") as f:
            f.truncate(1 << 40)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(KINDS), loader=st.sampled_from(["spec", "urdf", "scenario"]))
def test_files_that_are_not_regular_text_files(tmp_path, kind, loader):
    """A generator of the file kinds a path can name, through every loader: each is an
    InputError (a message, exit 2 at the CLI), never a hang or an exception escaping."""
    from generator.spec import load_spec
    from generator.spec.urdf import read_urdf
    from hil_runner.package import load_package
    from hil_runner.scenario import ScenarioError, load_scenario

    path = tmp_path / f"{kind}-{loader}.in"
    if os.path.lexists(path):
        return  # hypothesis repeats examples in one tmp_path
    _make(kind, path)
    if kind == "unreadable" and os.geteuid() == 0:
        return  # root reads anything
    errors = (InputError, ScenarioError)
    with pytest.raises(errors):
        if loader == "spec":
            load_spec(path)
        elif loader == "urdf":
            read_urdf(path)
        else:
            load_scenario(path, load_package(ROOT / "generated" / "planar3"))
