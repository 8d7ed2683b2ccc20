"""The closed loop in C (hil_runner/c/sil_loop.c) against the Python loop: the same
numbers bit for bit, for both controllers, both builds, an arm with m < n, a diverging
and a blowing-up run; and the CLI picks it where it covers the run."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT

from hil_runner.cli import main
from hil_runner.clib import Controller, PlantStep
from hil_runner.cloop import covers, run_c
from hil_runner.loop import run
from hil_runner.package import load_package
from hil_runner.scenario import load_scenario

CASES = [("planar3", "paper", "rv", "double"), ("planar3", "paper", "rvs", "float"),
         ("planar3", "paper", "baseline", "double"), ("planar3", "paper-literal", "rv", "double"),
         ("scara4", "scara4-circle", "rv", "double"), ("scara4", "scara4-circle", "rvs", "float"),
         ("puma560", "puma560-circle", "rv", "double")]


@pytest.mark.parametrize("robot,scenario,law,precision", CASES,
                         ids=["-".join(c) for c in CASES])
def test_c_loop_equals_python_loop_bit_for_bit(robot, scenario, law, precision, tmp_path):
    pkg = load_package(ROOT / "generated" / robot)
    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml", pkg)
    duration = min(sc.duration, 3.0)
    assert covers(pkg, sc, duration, "c")
    logs = []
    for use_c in (False, True):
        ctrl = Controller(pkg, precision, tmp_path)
        assert ctrl.init(sc.configs[law]) == 0
        logs.append(run_c(pkg, sc, ctrl, duration, build_dir=tmp_path) if use_c else
                    run(pkg, sc, ctrl, PlantStep(pkg, tmp_path, sc.plant.payload_delta),
                        duration))
    a, b = logs
    assert a.steps == b.steps and a.diverged == b.diverged
    assert a.diverged_reason == b.diverged_reason
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(value, b.arrays()[key], err_msg=key)
    assert a.stats == b.stats


def test_c_loop_stops_a_blown_up_run_like_the_python_loop(tmp_path):
    text = (ROOT / "scenarios" / "paper.yaml").read_text().replace("ts: 0.005 ", "ts: 0.1 ")
    path = tmp_path / "s.yaml"
    path.write_text(text)
    pkg = load_package(ROOT / "generated" / "planar3")
    sc = load_scenario(path, pkg)
    logs = []
    for use_c in (False, True):
        ctrl = Controller(pkg, "double", tmp_path)
        ctrl.init(sc.configs["rv"])
        logs.append(run_c(pkg, sc, ctrl, sc.duration, build_dir=tmp_path) if use_c else
                    run(pkg, sc, ctrl, PlantStep(pkg, tmp_path), sc.duration))
    a, b = logs
    assert a.diverged and b.diverged and "non-finite" in b.diverged_reason
    assert a.diverged_reason == b.diverged_reason and a.steps == b.steps
    np.testing.assert_array_equal(a.q, b.q)


def test_cli_picks_the_c_loop_where_it_covers_the_run(tmp_path):
    pkg = str(ROOT / "generated" / "planar3")
    res = CliRunner().invoke(main, ["sil", "--robot", pkg, "-q", "--duration", "1", "--out",
                                    str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "c" / "summary.json").read_text())["loop"] == "c"
    res = CliRunner().invoke(main, ["sil", "--robot", pkg, "-q", "--duration", "1", "--plant",
                                    "python", "--out", str(tmp_path / "p")])
    assert json.loads((tmp_path / "p" / "summary.json").read_text())["loop"] == "python"
    res = CliRunner().invoke(main, ["sil", "--robot", pkg, "-q", "--duration", "1", "--plant",
                                    "python", "--loop", "c", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "--loop python" in res.output
