"""URDFs that were accepted silently or answered unclearly (issue 24): reversed limits,
no links at all, no inertials anywhere."""

from __future__ import annotations

import re

from click.testing import CliRunner
from conftest import ROOT

from generator.cli import main as codegen

ARM = (ROOT / "robots" / "example_arm.urdf").read_text()


def _codegen(tmp_path, text: str):
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    r = CliRunner().invoke(codegen, [str(path), "--out", str(tmp_path / "out")])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exc_info
    assert not (tmp_path / "out").exists()
    return r.exit_code, r.output


def test_reversed_limits_are_refused_not_dropped(tmp_path):
    code, out = _codegen(tmp_path, ARM.replace('lower="-2.0" upper="2.0"',
                                               'lower="2" upper="-2"'))
    assert code == 2 and "lower 2 is above upper -2" in out, out


def test_an_empty_robot_says_it_has_no_links(tmp_path):
    code, out = _codegen(tmp_path, '<robot name="x"/>')
    assert code == 2 and "the robot has no links" in out and "()" not in out, out


def test_a_urdf_without_inertials_is_not_well_posed(tmp_path):
    bare = re.sub(r"<inertial>.*?</inertial>", "", ARM, flags=re.S)
    assert "<inertial>" not in bare
    code, out = _codegen(tmp_path, bare)
    assert code == 2 and "M(q) is singular" in out, out
