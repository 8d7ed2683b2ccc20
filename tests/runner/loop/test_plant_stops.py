"""The numpy plant's joint stops and extra damping (plant.unmodeled.joint_limits: stops,
damping with --plant python; docs/scenario.md). Truths: the spring-damper's own law, a
joint resting on its stop at the depth its static balance gives, and a fall the plant
without stops does not hold."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import FALLING_PUMA as FALL
from conftest import ROOT

from hil_runner.cli import main
from hil_runner.loop.pyloop import PythonPlant, stop_torque
from hil_runner.package import load_package

PUMA = ROOT / "generated" / "puma560"


def test_the_stop_pushes_past_a_limit_and_never_pulls():
    lo, hi, m, w = np.array([-1.0]), np.array([1.0]), np.array([0.5]), 100.0
    assert stop_torque(np.array([0.3]), np.array([5.0]), m, lo, hi, w)[0] == 0.0
    # 0.01 past the upper limit, still moving out at 0.2: spring and damper push back
    got = stop_torque(np.array([1.01]), np.array([0.2]), m, lo, hi, w)[0]
    assert got == pytest.approx(-0.5 * (w * w * 0.01 + 2 * w * 0.2), rel=1e-12)
    # leaving the stop faster than the spring pushes: the damper does not hold it back
    assert stop_torque(np.array([1.01]), np.array([-10.0]), m, lo, hi, w)[0] == 0.0
    assert stop_torque(np.array([-1.02]), np.array([-0.1]), m, lo, hi, w)[0] > 0.0


def test_a_joint_driven_into_its_stop_rests_at_its_static_depth():
    """The PUMA's elbow pushed towards its lower limit by 20 N m over gravity
    compensation, the other joints held at q0 by a PD: without stops it turns far past;
    with them it comes to rest just past the limit, where the spring carries the
    20 N m: e = 20 / (M_22 w^2)."""
    pkg = load_package(PUMA)
    plant = pkg.plant
    lo = pkg.manifest["joints"][2]["position_limits"][0]
    q0 = np.array([0.0, 0.0, lo + 0.3, 0.0, 0.0, 0.0])
    drive = np.array([0, 0, -20.0, 0, 0, 0])
    end = {}
    for stops in (False, True):
        p = PythonPlant(pkg, 0.005, stops=stops)
        state = np.concatenate([q0, np.zeros(6)])
        lowest = q0[2]
        for _ in range(800):  # 4 s
            q, qd = state[:6], state[6:]
            m = np.diag(plant.mass_matrix(q))
            hold = -m * (400.0 * (q - q0) + 40.0 * qd)  # 20 rad/s on every joint but
            hold[2] = 0.0                                # the elbow
            state, _, _ = p(state, plant.gravity(q) + hold + drive)
            lowest = min(lowest, state[2])
        end[stops] = (lowest, state, p)
    assert end[False][0] < lo - 0.2, end[False][0]
    lowest, state, p = end[True]
    assert lowest > lo - 0.02, lowest  # it hits the stop at speed: a little soft
    q, qd = state[:6], state[6:]
    assert np.max(np.abs(qd)) < 1e-4, qd  # at rest (the spec's viscous friction damps)
    depth = lo - q[2]
    want = 20.0 / (plant.mass_matrix(q)[2, 2] * p.omega_stop ** 2)
    assert depth > 0 and abs(depth - want) < 0.02 * want, (depth, want)


def test_extra_damping_slows_a_free_joint_as_its_law_says():
    """A viscous d q_dot beyond the spec's: the wrist spinning loses speed faster, and
    over a period h short enough for q_dot to stay what it was the difference is the
    derivative's, M^-1 [0 .. d q_dot] h (to O(h))."""
    pkg = load_package(PUMA)
    q0 = np.zeros(6)
    qd0 = np.array([0, 0, 0, 0, 0, 2.0])  # the wrist's last joint
    state = np.concatenate([q0, qd0])
    tau = pkg.plant.gravity(q0)  # hold the arm: only the wrist moves
    h, d = 1e-5, 0.01
    plain = PythonPlant(pkg, h)(state, tau)[0]
    damped = PythonPlant(pkg, h, damping=np.array([0, 0, 0, 0, 0, d]))(state, tau)[0]
    M = pkg.plant.mass_matrix(q0)
    slowed = plain[11] - damped[11]
    want = np.linalg.solve(M, np.array([0, 0, 0, 0, 0, d * 2.0]))[5] * h
    assert slowed > 0 and abs(slowed - want) < 0.01 * want, (slowed, want)


def test_stops_on_the_numpy_plant_hold_a_falling_arm(tmp_path):
    """The falling PUMA: with joint_limits: stops on --plant python every joint stays at
    its limits and the run does not say it left them; the compiled plant refuses the
    item and names the plants that hold it."""
    sc = tmp_path / "stops.yaml"
    sc.write_text(FALL + "plant: {unmodeled: {joint_limits: stops}}\n")
    args = ["sil", "--robot", str(PUMA), "--scenario", str(sc), "--controller", "rv",
            "--figures", "none", "--quiet"]
    res = CliRunner().invoke(main, [*args, "--plant", "python", "--out", str(tmp_path / "p")])
    assert res.exit_code == 0, res.output
    with np.load(tmp_path / "p" / "log.npz") as log:
        q = log["q"]
    lim = np.array([j["position_limits"] for j in load_package(PUMA).manifest["joints"]])
    assert np.all(q > lim[:, 0] - 0.02) and np.all(q < lim[:, 1] + 0.02)
    summary = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert not [w for w in summary["warnings"] if "left its position limits" in w]
    res = CliRunner().invoke(main, [*args, "--plant", "c", "--out", str(tmp_path / "c")])
    assert res.exit_code != 0 and "joint_limits" in res.output, res.output
    assert "--plant python" in res.output and "Traceback" not in res.output
