"""The one run entry (hil_runner.runs.run): the CLI, api.simulate and the sweep workers
take the same loop for the same run, and get the same numbers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT

from hil_runner import runs
from hil_runner.api import simulate
from hil_runner.cli import main
from hil_runner.package import RunnerError, load_package
from hil_runner.scenario import load_scenario
from hil_runner.sweep import execute

PLANAR3 = ROOT / "generated" / "planar3"
PAPER = ROOT / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    pkg = load_package(PLANAR3)
    sc = load_scenario(PAPER, pkg)
    builds = runs.Builds(tmp_path_factory.mktemp("build"))
    return pkg, sc, builds


def test_the_loop_is_chosen_by_what_the_run_needs(parts):
    pkg, sc, builds = parts
    ctrl = runs.controller(pkg, sc, "rv", "double", builds)
    assert runs.choose_loop(pkg, sc, ctrl, 1.0) == "c"
    assert runs.choose_loop(pkg, sc, ctrl, 1.0, loop="python") == "python"
    assert runs.choose_loop(pkg, sc, ctrl, 1.0, plant="python") == "python"
    noisy = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, noise={"q": 1e-5}))
    assert runs.choose_loop(pkg, noisy, ctrl, 1.0) == "python"
    with pytest.raises(RunnerError, match="--loop c"):
        runs.choose_loop(pkg, noisy, ctrl, 1.0, loop="c")

    class Remote:  # a controller behind a link: any object with step and snapshot
        precision = "float"

    assert runs.choose_loop(pkg, sc, Remote(), 1.0) == "python"
    with pytest.raises(RunnerError, match="choose one of"):
        runs.choose_loop(pkg, sc, ctrl, 1.0, loop="fast")


def test_the_api_the_cli_and_a_sweep_run_the_same_run(parts, tmp_path):
    pkg, sc, builds = parts
    api = simulate(PLANAR3, PAPER, "rvs", duration=2.0, build_dir=builds.build_dir)
    assert api.summary["loop"] == "c"
    out = tmp_path / "cli"
    r = CliRunner().invoke(main, ["sil", "--robot", str(PLANAR3), "--scenario", str(PAPER),
                                  "--controller", "rvs", "--duration", "2", "--out", str(out),
                                  "-q"])
    assert r.exit_code == 0, r.output
    with np.load(out / "log.npz") as cli:
        for key, value in api.arrays.items():
            assert np.array_equal(cli[key], value), key
    job = execute.Job(sample=0, controller="rvs", values=(), seed=0, robot=str(PLANAR3),
                      scenario=str(PAPER), precision="double", duration=2.0, tolerance=1e-3,
                      build_dir=str(builds.build_dir))
    row = execute.run_one(job)
    assert row["loop"] == "c"
    assert row["final_position_error"] == api.summary["final_position_error"]


def test_a_plant_binds_its_period_and_a_package_without_plant_py_is_refused(parts, tmp_path):
    pkg, sc, builds = parts
    step = builds.plant(pkg, sc, "c")
    assert step.ts == sc.ts and builds.plant(pkg, sc, "c") is step  # built once
    state = np.concatenate([sc.q0, sc.q_dot0])
    nxt, x, x_dot = step(state, np.zeros(pkg.n))
    same, x0, _ = step.sense(state)
    assert np.array_equal(same, state) and not np.array_equal(nxt, state)
    np.testing.assert_allclose(x0, pkg.plant.fk(sc.q0), atol=1e-12)
    copy = tmp_path / "copy"
    copy.mkdir()
    for f in PLANAR3.iterdir():
        if f.is_file() and f.name != "plant.py":
            (copy / f.name).write_bytes(f.read_bytes())
    with pytest.raises(RunnerError, match="no plant.py"):
        runs.Builds().plant(load_package(copy), sc, "python")
