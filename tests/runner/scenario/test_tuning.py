"""Gains in normalised form (hil_runner.scenario.tuning): K from a bandwidth reproduces the
paper's printed K; M(q; a_d) from the regressor is plant.py's M; `gains: auto` makes RV
and RVS converge on every shipped arm (and, in tests/runner/test_pose.py, on a UR5 read
from its URDF that the constants were not chosen on, with an unknown 1.5 kg payload, in
the full pose task); bad forms are refused with a located message."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from hil_runner.api import simulate
from hil_runner.package import load_package
from hil_runner.scenario import ScenarioError, load_scenario, tuning

AUTO = [("planar3", "paper"), ("scara4", "scara4-circle"), ("puma560", "puma560-circle")]


def _with_gains(name: str, gains: str, tmp_path: Path) -> Path:
    text = (ROOT / "scenarios" / f"{name}.yaml").read_text()
    text = text[:text.index("gains:")] + gains + "\n\n" + text[text.index("safety:"):]
    path = tmp_path / f"{name}-auto.yaml"
    path.write_text(text)
    return path


def test_mass_matrix_from_the_regressor_is_plant_py_s():
    for robot in ("planar3", "scara4", "puma560"):
        plant = load_package(ROOT / "generated" / robot).plant
        q = np.random.default_rng(1).uniform(-1, 1, plant.N)
        np.testing.assert_allclose(tuning.mass_matrix(plant, q, np.asarray(plant.A_D)),
                                   plant.mass_matrix(q), rtol=1e-10, atol=1e-12)


def test_k_from_a_bandwidth_is_the_papers_k(tmp_path):
    """paper.yaml's K is 30 M(q0; a_d), printed to 5 digits; the bandwidth form scales
    M(q0; a_d_hat(0)) = 0.8 M(q0; a_d), so 37.5 1/s gives the same matrix."""
    text = (ROOT / "scenarios" / "paper.yaml").read_text()
    K_rows = re.search(r"  K: (\[\[.*?\]\])", text, re.S).group(1)
    path = tmp_path / "bw.yaml"
    path.write_text(text.replace(K_rows, "{bandwidth: 37.5}"))
    pkg = load_package(ROOT / "generated" / "planar3")
    auto, hand = load_scenario(path, pkg), load_scenario(ROOT / "scenarios" / "paper.yaml",
                                                         pkg)
    np.testing.assert_allclose(auto.configs["rv"].K, hand.configs["rv"].K, rtol=2e-4,
                               atol=1e-5)


@pytest.mark.parametrize("robot,scenario", AUTO, ids=[r for r, _ in AUTO])
def test_gains_auto_converge_on_every_shipped_arm(robot, scenario, tmp_path):
    path = _with_gains(scenario, "gains: auto", tmp_path)
    for law in ("rv", "rvs"):
        run = simulate(ROOT / "generated" / robot, path, law, build_dir=tmp_path)
        s = run.summary
        assert not s["diverged"]["diverged"], (law, s["diverged"])
        assert s["final_position_error"] < 1e-3, (law, s["final_position_error"])


@pytest.mark.parametrize("gains,needle", [
    ("gains:\n  K: {bandwidth: 1000}\n  rv: {alpha: 10}", "makes the discrete loop ring"),
    ("gains:\n  K: {bandwidth: -3}\n  rv: {alpha: 10}", "gains.K.bandwidth"),
    ("gains:\n  rv: {alpha: {fraction: 0}, K: auto}", "gains.rv.alpha.fraction"),
    ("gains:\n  rv: {alpha: {fraction: many}}", "gains.rv.alpha.fraction"),
    ("gains:\n  rv: {alpha: 3, Gamma_d: {rate: -1}}", "gains.rv.Gamma_d.rate"),
    ("gains:\n  rv: {alpha: 3, Gamma_k: {speed: 2}}", "gains.rv.Gamma_k"),
    ("gains: automatic", "gains"),
])
def test_bad_normalised_gains_are_located(gains, needle, tmp_path):
    path = _with_gains("paper", gains, tmp_path)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path, load_package(ROOT / "generated" / "planar3"))
    assert needle in str(exc.value), str(exc.value)


def test_tune_freezes_the_resolved_gains_as_numbers(tmp_path):
    from click.testing import CliRunner

    from hil_runner.cli import main

    src = _with_gains("scara4-circle", "gains: auto", tmp_path)
    robot = str(ROOT / "generated" / "scara4")
    out = tmp_path / "tuned.yaml"
    r = CliRunner().invoke(main, ["tune", "--robot", robot, "--scenario", str(src),
                                  "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "Gamma_d" in r.output and "tool_z" in r.output  # per parameter, by name
    pkg = load_package(robot)
    auto, frozen = load_scenario(src, pkg), load_scenario(out, pkg)
    assert "auto" not in out.read_text().split("gains:")[1].split("safety:")[0]
    for law in ("rv", "rvs"):
        for name in ("alpha", "K", "Gamma_k", "Gamma_d", "W"):
            np.testing.assert_array_equal(getattr(auto.configs[law], name),
                                          getattr(frozen.configs[law], name), err_msg=name)
    again = CliRunner().invoke(main, ["tune", "--robot", robot, "--scenario", str(src),
                                      "--out", str(out)])
    assert again.exit_code == 2 and "exists" in again.output
