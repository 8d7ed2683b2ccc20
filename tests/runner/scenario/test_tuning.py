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


def test_auto_k_rises_for_friction_within_what_the_period_allows():
    """K = bandwidth M(q0), but a joint whose friction (viscous plus Coulomb per rad/s)
    would dwarf that K gets a higher bandwidth, up to FRICTION_TS / ts; K stays
    symmetric positive definite, and without friction it is bandwidth M exactly."""
    from hil_runner.scenario import tuning

    rng = np.random.default_rng(0)
    A = rng.normal(size=(4, 4))
    M = 1e-4 * A @ A.T + np.diag([2.0, 1.0, 0.5, 0.002])  # a light last joint
    assert np.array_equal(tuning.k_of(20.0, M, np.zeros(4), 1e-3), 20.0 * M)
    friction = np.array([0.0, 0.0, 0.0, 1.0])
    K = tuning.k_of(20.0, M, friction, 1e-3)
    np.testing.assert_allclose(K, K.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(K).min() > 0
    cap = tuning.FRICTION_TS / 1e-3
    assert K[3, 3] == pytest.approx(min(tuning.FRICTION_FACTOR * 1.0, cap * M[3, 3]))
    np.testing.assert_allclose(K[:3, :3], 20.0 * M[:3, :3], rtol=1e-12)


def test_a_k_far_under_a_joints_friction_is_warned_about(tmp_path):
    """scara4-circle's tool roll with K a fiftieth of its own: under a tenth of its
    friction, which the loader says (once per joint, naming both laws) with what to do;
    the scenario as shipped draws no such warning."""
    pkg = load_package(ROOT / "generated" / "scara4")
    assert not any("friction" in w for w in
                   load_scenario(ROOT / "scenarios" / "scara4-circle.yaml", pkg).warnings)
    text = (ROOT / "scenarios" / "scara4-circle.yaml").read_text()
    assert "  K: [40.0, 12.0, 60.0, 0.01]" in text
    path = tmp_path / "weak.yaml"
    path.write_text(text.replace("  K: [40.0, 12.0, 60.0, 0.01]",
                                 "  K: [40.0, 12.0, 60.0, 0.0002]"))
    said = [w for w in load_scenario(path, pkg).warnings if "friction" in w]
    assert len(said) == 1 and "tool_roll" in said[0] and "rv " in said[0], said
    assert "give K: auto" in said[0] and "hil-run identify" in said[0], said
    # with K: auto already (the new-arm bench's Unitree Z1 wrist), the way out is a
    # shorter period, not the auto K it already has
    auto = tmp_path / "auto.yaml"
    auto.write_text(text.replace("  K: [40.0, 12.0, 60.0, 0.01]", "  K: auto")
                    .replace("ts: 0.001", "ts: 0.02"))
    said = [w for w in load_scenario(auto, pkg).warnings if "friction" in w]
    assert len(said) == 1 and "tool_roll" in said[0], said  # at 50 Hz the cap is 7.5 1/s
    assert "give K: auto" not in said[0] and "shorter ts" in said[0], said


def test_gains_auto_converge_on_a_ur5_with_real_joint_friction(tmp_path):
    """The UR5 of example-robot-data with 1 N m of Coulomb and 1 N m s/rad of viscous
    friction on every joint (the new-arm report's), pose task: 20 M(q0) gave its wrist
    K = 0.27 against 1.6 of friction (the initial estimates'); the friction floor
    raises it to what the 2 ms period allows, and RV and RVS converge in position and
    orientation with gains: auto."""
    import yaml
    from conftest import ur5_urdf

    from generator.emit.package_files import render_package, write_package
    from generator.robot_model import build_model
    from generator.spec import parse_spec
    from generator.spec.urdf import spec_text

    doc = yaml.safe_load(spec_text(ur5_urdf(), "base_link", "tool0", name="ur5",
                                   task=["x", "y", "z", "rx", "ry", "rz"],
                                   uncertain=["o2_y", "o3_z"],
                                   extra="payload: {mass: 0.5, position: tip}"))
    for link in doc["links"]:
        link["friction"] = {"viscous": 1.0, "coulomb": 1.0}
    out = tmp_path / "ur5f"
    write_package(render_package(build_model(parse_spec(yaml.safe_dump(doc))), "double"),
                  out)
    pkg = load_package(out)
    sc = load_scenario(ROOT / "scenarios" / "ur5-pose.yaml", pkg)
    M = tuning.mass_matrix(pkg.plant, sc.q0, sc.configs["rv"].a_d0)
    K = sc.configs["rv"].K
    assert K[5, 5] > 3 * tuning.AUTO_BANDWIDTH * M[5, 5], (K[5, 5], M[5, 5])
    for law in ("rv", "rvs"):
        s = simulate(out, ROOT / "scenarios" / "ur5-pose.yaml", law, build_dir=tmp_path).summary
        assert not s["diverged"]["diverged"], (law, s["diverged"])
        assert s["final_position_error"] < 2e-3, (law, s["final_position_error"])
        # the orientation still swings by a few mrad at 6 s (RV: 12, 15, 12, 9, 6, 6 mrad
        # at 1..6 s): judged on the last second's worst, not the last sample's phase
        worst = s["max_orientation_error_last_second"]
        assert worst < 12e-3 and s["final_orientation_error"] < 7e-3, (law, worst, s[
            "final_orientation_error"])


def test_frozen_gains_drop_rounding_noise_the_loader_would_refuse(tmp_path):
    """hil-run excite wrote the TIAGo arm's Gamma_d with a 2.3e-17 entry (the rounding
    of the products it came from) and then refused its own scenario ("too small to be a
    quantity"). Frozen gains write such entries as 0, and the file loads; entries that
    are small but real stay."""
    from dataclasses import replace

    pkg = load_package(ROOT / "generated" / "scara4")
    base = load_scenario(ROOT / "scenarios" / "scara4-circle.yaml", pkg)
    G = np.array(base.configs["rvs"].Gamma_d, dtype=float)
    noisy = G.copy()
    noisy[0, 1] = noisy[1, 0] = 2.31e-17
    noisy[2, 3] = noisy[3, 2] = 1e-9 * np.abs(G).max()  # small, not noise: kept
    configs = dict(base.configs, rvs=replace(base.configs["rvs"], Gamma_d=noisy))
    block = tuning.gains_block(configs, "a test")
    text = (ROOT / "scenarios" / "scara4-circle.yaml").read_text()
    path = tmp_path / "frozen.yaml"
    path.write_text(tuning.replace_gains(text, block))
    got = np.array(load_scenario(path, pkg).configs["rvs"].Gamma_d, dtype=float)
    assert got[0, 1] == got[1, 0] == 0.0
    assert got[2, 3] == noisy[2, 3]
    np.testing.assert_array_equal(np.diag(got), np.diag(G))
