"""Hostile command lines (issue 24's classes): each ends in a clear message and the exit
code the README gives, never a traceback, a huge allocation or a silent accept."""

from __future__ import annotations

import json
import shutil

import pytest
from click.testing import CliRunner
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_runner.cli import main

PLANAR3 = ROOT / "generated" / "planar3"
SCARA4 = ROOT / "generated" / "scara4"
PAPER = ROOT / "scenarios" / "paper.yaml"


def _hil(*args):
    r = CliRunner().invoke(main, [*map(str, args)])
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exc_info
    return r.exit_code, r.output


@pytest.mark.parametrize("option,value,expected", [
    ("--duration", "nan", "give a finite number"), ("--duration", "inf", "finite"),
    ("--duration", "-1", "must be > 0"), ("--duration", "1e7", "steps (at most"),
    ("--duration", "1e300", "must be <= 1e+08"), ("--duration", "abc", "is not a number"),
])
def test_non_finite_and_huge_sil_numbers_exit_2(tmp_path, option, value, expected):
    code, out = _hil("sil", "--robot", PLANAR3, option, value, "--out", tmp_path / "r", "-q")
    assert code == 2 and expected in out, out
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("value,expected", [("inf", "finite"), ("nan", "finite"),
                                            ("0", ">= 0.001"), ("1e9", "<= 3600")])
def test_pil_timeouts_are_checked(tmp_path, value, expected):
    code, out = _hil("pil", "--robot", PLANAR3, "--timeout", value, "--out", tmp_path / "r")
    assert code == 2 and expected in out, out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                 st.text(max_size=12), st.integers(-10**30, 10**30).map(str)))
def test_any_duration_text_is_run_or_refused_cleanly(value):
    """Whatever --duration says that is not a valid number of seconds is refused (exit
    2) before anything is read, built or written."""
    import math

    try:
        x = float(value.strip())
    except ValueError:
        x = None
    if x is not None and math.isfinite(x) and 0 < x <= 1e8:
        return  # a valid duration: running it is not the point here
    r = CliRunner().invoke(main, ["sil", "--robot", str(PLANAR3), "--duration", value,
                                  "--out", str(ROOT / "tests" / "never-written"), "-q"])
    assert not (ROOT / "tests" / "never-written").exists()
    assert r.exit_code == 2, (value, r.output)
    assert r.exception is None or isinstance(r.exception, SystemExit)


def test_a_repeated_inject_kind_is_refused(tmp_path):
    code, out = _hil("pil", "--robot", PLANAR3, "--inject", "drop=0.1,drop=0.2", "--out",
                     tmp_path / "r")
    assert code == 2 and "drop given more than once" in out, out


def test_compare_the_same_run_twice_and_runs_of_other_tasks(tmp_path):
    code, out = _hil("sil", "--robot", PLANAR3, "--duration", "0.3", "--out", tmp_path / "a",
                     "-q")
    assert code == 0, out
    code, out = _hil("compare", tmp_path / "a", tmp_path / "a", "--out", tmp_path / "twice")
    assert code == 0 and (tmp_path / "twice" / "fig7_estimates.png").is_file(), out
    code, out = _hil("sil", "--robot", SCARA4, "--scenario", "scara4-circle", "--duration",
                     "0.3", "--out", tmp_path / "s", "-q")
    assert code == 0, out
    code, out = _hil("compare", tmp_path / "a", tmp_path / "s", "--out", tmp_path / "mixed")
    assert code == 2 and "different tasks (x, y, phi; x, y, z" in out.replace(
        "x, y, z; x, y, phi", "x, y, phi; x, y, z"), out
    assert not (tmp_path / "mixed").exists()


def test_more_workers_than_cores_are_capped_with_a_note(tmp_path):
    code, out = _hil("sweep", "--robot", PLANAR3, "--controller", "rv", "--samples", "2",
                     "--duration", "0.2", "--workers", "1000", "--out", tmp_path / "s", "-q")
    assert code == 0 and "--workers 1000 on" in out and "running" in out, out
    meta = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert meta["completed"] == 2 and "1000" not in meta["executor"]


def test_a_failed_build_exits_1_and_an_inconsistent_manifest_2(tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(PLANAR3, broken, ignore=shutil.ignore_patterns("__pycache__"))
    (broken / "controller.c").write_text("this is not C\n")
    code, out = _hil("sil", "--robot", broken, "--out", tmp_path / "r", "-q")
    assert code == 1 and "compiling" in out, out
    odd = tmp_path / "odd"
    shutil.copytree(PLANAR3, odd, ignore=shutil.ignore_patterns("__pycache__"))
    manifest = json.loads((odd / "manifest.json").read_text())
    manifest["n"] = 4
    (odd / "manifest.json").write_text(json.dumps(manifest))
    code, out = _hil("sil", "--robot", odd, "--out", tmp_path / "r2", "-q")
    assert code == 2 and "inconsistent (n = 4 but 3 joints)" in out, out


def test_a_scenario_name_with_control_characters_is_not_printed_raw(tmp_path):
    code, out = _hil("sil", "--robot", PLANAR3, "--scenario", "pa\x1b[2Jper", "--out",
                     tmp_path / "r")
    assert code == 2 and "\x1b" not in out and "\\x1b" in out, out
