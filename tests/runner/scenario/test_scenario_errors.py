"""Every class of scenario mistake the strict loader catches: one located message
(file:line: key.path: ...), exit 2, no traceback, nothing written. Each case was
accepted silently or crashed before the scenario went through contract.located."""

from __future__ import annotations

import pytest
from click.testing import CliRunner
from conftest import ROOT

from hil_runner.cli import main

PAPER = (ROOT / "scenarios" / "paper.yaml").read_text()
PKG = str(ROOT / "generated" / "planar3")

CASES = [  # (what to replace, replacement, expected fragment of the message)
    # accepted silently before, and diverging or meaningless (issue 24)
    ("  center: [0.072593, 0.173098]   # m = lambda * (1.6755, 3.9952)\n  radius: 0.012998", "  center: [-0.15, 0.173098]\n  radius: 0.222593", "trajectory: x_d(t = 0.125 s) = "),
    ("  hold: {phi: pi/2}", "  hold: {phi: pi/2, x: 0.1}", "trajectory.hold.x: x is one of the circle's axes"),
    ("  omega: pi ", "  omega: 1e6 ", "trajectory.omega: 1e+06 rad/s at ts = 0.005 s turns 5e+03 rad a period"),
    ("  a_d: {scale: 0.8}", "  a_d: {scale: 0}", "estimates.a_d.scale: a scale of the truth must be > 0"),
    ("  a_k: {scale: [1.2, 0.8, 1.2]}", "  a_k: {scale: [1.2, -1, 1.2]}", "estimates.a_k.scale: a scale of the truth must be > 0"),
    ("  q: ik\n", "  q: [7.52874, -1.69170, 2.01694]\n", "initial_state.q: q[0] = 7.52874 is outside joint"),
    ("  safe_mode: gravity   #", "  projection: {scale_min: 0.9, scale_max: 1.1}\n  safe_mode: gravity   #", "safety.projection: the box excludes the initial estimate a_d[0]"),
    ("stop:\n  position_error: 0.1", "plant: {paylaod: 2.0}\nstop:\n  position_error: 0.1", "plant.paylaod: unknown key 'paylaod' (allowed: torque_limits, noise, encoder_counts, payload, seed, unmodeled)"),
    ("  type: circle\n", "  type: circle\n  speed: 2\n", "trajectory.speed: unknown key 'speed'"),
    ("  type: circle\n", "  type: circle\n  spin: {axis: [0, 0, 1], rate: 0.1}\n", "trajectory.spin: turns the tool's orientation, which this task (x, y, phi) does not hold"),
    ("  q: ik\n", "  q: ik\n  qdot: track\n", "initial_state.qdot: unknown key 'qdot'"),
    ("  safe_mode: gravity", "  safe_mode: gravity\n  watchdog: 1", "safety.watchdog: unknown key"),
    ("  position_error: 0.1", "  position_error: 0.1\n  time: 3", "stop.time: unknown key"),
    ("ts: 0.005 ", "ts: 0.005\nts: 0.001 ", "ts: key given twice"),
    ("rv:  {alpha: 10, beta: 0.5, Gamma_k: 300}", "rv:  {alpha: 10, beta: 0.5, Gamma_k: -300}", "gains.rv.Gamma_k: must be positive semi-definite"),
    ("rv:  {alpha: 10, beta: 0.5, Gamma_k: 300}", "rv:  {alpha: 10, beta: 0.5, Gamma_k: [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}", "gains.rv.Gamma_k: must be symmetric"),
    ("Gamma_d: {inertia: 1.0e-4, gravity: 1.0}", "Gamma_d: {inertia: -1.0e-4, gravity: 1.0}", "gains.Gamma_d: must be positive semi-definite"),
    ("rv:  {alpha: 10, beta: 0.5, Gamma_k: 300}", "rv:  {alpha: 10, beta: -0.5, Gamma_k: 300}", "gains.rv.beta: must be >= 0, got -0.5"),
    ("rv:  {alpha: 10, beta: 0.5, Gamma_k: 300}", "rv:  {alpha: -10, beta: 0.5, Gamma_k: 300}", "gains.rv.alpha: must be > 0"),
    ("  K: [[0.33328, 0.14270, 0.12481],", "  K: [[-0.33328, 0.14270, 0.12481],", "gains.K: must be positive definite"),
    ("name: paper\n", "name: ../../escaped\n", "name: got '../../escaped': a run name is"),
    ("name: paper\n", "name: /tmp/abs\n", "name: got '/tmp/abs'"),
    ("name: paper\n", "name: \"paper\\n\"\n", "name: got 'paper\\n'"),
    ("gains:\n", "gains: 5\nunused:\n", "gains: expected a mapping"),
    ("stop:\n  position_error: 0.1", "plant: {noise: 0.1}\nstop:\n  position_error: 0.1", "plant.noise: expected a mapping"),
    ("stop:\n  position_error: 0.1", "plant: {noise: {tau: [0.1, 0.2]}}\nstop:\n  position_error: 0.1", "plant.noise.tau: expected a list of 3 numbers, got a list of 2"),
    ("stop:\n  position_error: 0.1", "plant: {noise: {tau: -0.1}}\nstop:\n  position_error: 0.1", "plant.noise.tau: must be >= 0"),
    ("stop:\n  position_error: 0.1", "plant: {noise: {tau: [0.1, -0.2, 0.1]}}\nstop:\n  position_error: 0.1", "plant.noise.tau: a standard deviation must be >= 0"),
    ("stop:\n  position_error: 0.1", "plant: {noise: {tau: [0.1, .nan, 0.1]}}\nstop:\n  position_error: 0.1", "plant.noise.tau[1]: expected a finite number"),
    ("  q: ik\n", "  q: [0.1, 0.2]\n", "initial_state.q: expected a list of 3 numbers, got a list of 2"),
    ("ts: 0.005 ", "ts: 1e-9 ", "ts: must be >= 1e-05"),
    ("duration: 10.0 ", "duration: 1e9 ", "duration: 1e+09 s at ts = 0.005 s is"),
    ("duration: 10.0 ", "duration: .inf ", "duration: expected a finite number"),
    ("  radius: 0.012998", "  radius: 1e999", "trajectory.radius: expected a finite number"),
    ("  omega: pi ", "  omega: 2pie ", "trajectory.omega: expected a number of radians, a multiple of pi"),
    ("  cond_max: 1.0e4", "  cond_max: 0.5", "safety.cond_max: must be > 1"),
    ("  safe_mode: gravity", "  safe_mode: panic", "safety.safe_mode: got 'panic' (allowed: zero, gravity)"),
    ("stop:\n  position_error: 0.1", "plant: {encoder_counts: 2.5}\nstop:\n  position_error: 0.1", "plant.encoder_counts: expected a whole number"),
    ("stop:\n  position_error: 0.1", "plant: {seed: -1}\nstop:\n  position_error: 0.1", "plant.seed: must be in [0, 4294967295]"),
    ("  a_d: {scale: 0.8}", "  a_d: {scale: 0.8, a1: 2}", "estimates.a_d: give either {scale: s} or values"),
    ("  hold: {phi: pi/2}", "  hold: {psi: pi/2}", "trajectory.hold.psi: unknown key 'psi' (allowed: x, y, phi)"),
    ("robot: planar3", "robot: puma560", "robot: scenario is for 'puma560', the package is 'planar3'"),
]


def _run(tmp_path, text: str | bytes):
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["sil", "--robot", PKG, "--scenario", str(bad), "-q",
                                       "--out", str(out)])
    return bad, out, result


@pytest.mark.parametrize("old,new,expected", CASES, ids=[c[2][:40] for c in CASES])
def test_bad_scenario_gives_located_message_and_exit_2(tmp_path, old, new, expected):
    assert old in PAPER, "test case does not apply to the shipped scenario"
    bad, out, result = _run(tmp_path, PAPER.replace(old, new, 1))
    assert result.exit_code == 2, result.output
    assert expected in result.output, result.output
    line = result.output.split(f"{bad}:", 1)[1].split(":", 1)[0]
    assert line.isdigit(), result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert not out.exists()


def test_binary_file_is_refused(tmp_path):
    bad, out, result = _run(tmp_path, b"\x89PNG\r\n\x1a\n\x00\xff\xfe" * 10)
    assert result.exit_code == 2 and "not UTF-8 text" in result.output, result.output
    assert not out.exists()


def test_shared_gain_reported_once_at_its_own_line(tmp_path):
    """gains.K serves rv, rvs and baseline: a wrong K is one problem, at K's line."""
    text = PAPER.replace("  K: [[0.33328, 0.14270, 0.12481],", "  K: [[-0.33328, 0.14270, 0.12481],")
    bad, out, result = _run(tmp_path, text)
    assert result.output.count("gains.K: must be positive definite") == 1, result.output
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith("  K: [["))
    assert f"{bad}:{line}: gains.K" in result.output


def test_anchored_value_reported_once_at_the_anchor(tmp_path):
    text = PAPER.replace("rv:  {alpha: 10, beta: 0.5, Gamma_k: 300}",
                         "rv:  {alpha: 10, beta: 0.5, Gamma_k: &gk -300}").replace(
        "rvs: {alpha: 1.5, Gamma_k: 300,", "rvs: {alpha: 1.5, Gamma_k: *gk,")
    bad, out, result = _run(tmp_path, text)
    assert result.exit_code == 2
    assert result.output.count("must be positive semi-definite") == 1, result.output
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "&gk" in s)
    assert f"{bad}:{line}: gains.rv.Gamma_k" in result.output


def test_all_problems_reported_at_once(tmp_path):
    text = PAPER.replace("ts: 0.005 ", "ts: -1 ").replace("  safe_mode: gravity", "  safe_mode: x")
    _, _, result = _run(tmp_path, text)
    assert result.exit_code == 2 and "ts:" in result.output and "safety.safe_mode" in result.output
