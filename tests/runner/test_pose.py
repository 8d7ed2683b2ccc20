"""The full pose task (task [x, y, z, rx, ry, rz]) on a UR5, from its URDF and from its
published DH table: kernels against independent truths (SciPy's rotations, finite
differences of the tool frame), the float kernels free of floating-point exceptions on
the inputs where log R branches, and the closed loop converging in position and
orientation with the model's default gains, in double SIL and in float PIL.

The packages are made once per module (the URDF arm in both precisions, the DH arm in
double); the shipped scenario ur5-pose is the one the URDF arm runs."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import (
    ROOT,
    STAND_INS,
    WARN,
    cross_compile,
    need_tool,
    ur5_dh_bodies,
    ur5_dh_text,
    ur5_pose_package,
    ur5_urdf,
)
from scipy.spatial.transform import Rotation

from hil_runner.api import simulate
from hil_runner.cli import main as hil_run
from hil_runner.package import load_package
from hil_runner.scenario import load_scenario

POSE = ["x", "y", "z", "rx", "ry", "rz"]
SCENARIO = ROOT / "scenarios" / "ur5-pose.yaml"
Q_GUESS = [0.3, -1.2, 1.6, -0.4, 1.2, 0.2]


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("pose")


@pytest.fixture(scope="module")
def build(root) -> Path:
    """One build folder for the module: its runs share the packages' compiled libraries
    (cached by content, as a user's build/ folder is)."""
    return root / "build"


@pytest.fixture(scope="module")
def ur5(tmp_path_factory) -> Path:
    """The UR5 from its URDF, pose task, two uncertain lengths, double and float."""
    return ur5_pose_package(tmp_path_factory)


@pytest.fixture(scope="module")
def ur5dh(root) -> Path:
    """The UR5 from its DH table (inertials from the URDF), pose task, double."""
    from generator.emit.package_files import render_package, write_package
    from generator.robot_model import build_model
    from generator.spec import parse_spec

    spec = parse_spec(ur5_dh_text(ur5_dh_bodies(), task="[x, y, z, rx, ry, rz]",
                                  extra="payload: {mass: 0.5, position: tip}\n"))
    write_package(render_package(build_model(spec), "double"), root / "ur5dh")
    return root / "ur5dh"


def _plant(path: Path):
    return load_package(path).plant


def _scenario(plant, robot: str, out: Path, *, q0=None, spin: str = "", name: str = "pose",
              duration: float = 6.0) -> Path:
    """The ur5-pose scenario written for ``plant``'s frames: the circle's centre and the
    held orientation are the tool's at Q_GUESS (the DH and URDF bases differ by Rz(pi),
    their tool frames by a constant rotation). ``q0``: start there instead of on the
    path (an initial pose error to converge from)."""
    x = [float(v) for v in plant.fk(np.array(Q_GUESS))]
    init = f"q: {[float(v) for v in q0]}" if q0 is not None else "q: ik"
    a_k = ", a_k: {scale: [1.2, 0.8]}" if len(plant.A_K) else ""
    text = (f"name: {name}\nrobot: {robot}\nts: 0.002\nduration: {duration}\n"
            f"trajectory: {{type: circle, axes: [x, z], center: [{x[0]!r}, {x[2]!r}], "
            f"radius: 0.05, omega: pi, hold: {{y: {x[1]!r}, rx: {x[3]!r}, ry: {x[4]!r}, "
            f"rz: {x[5]!r}}}{spin}}}\n"
            f"initial_state: {{{init}, q_guess: {Q_GUESS}, q_dot: track}}\n"
            f"estimates: {{a_d: {{scale: 0.8}}{a_k}}}\n"
            "gains: auto\nplant: {payload: 2.0}\nstop: {position_error: 0.1}\n")
    path = out / f"{name}.yaml"
    path.write_text(text)
    return path


def test_pose_kernels_against_scipy_and_finite_differences(ur5, root):
    """x ends in log R (SciPy's rotation vector of the tool's R), J's last rows are the
    world angular velocity (vee(R_dot R^T) by central differences), and the compiled
    float task_error equals plant.py's (numpy, its own code) on random and edge inputs."""
    from generator.verify.compiled import CompiledKernels

    plant = _plant(ur5)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, qd = rng.uniform(-3, 3, 6), rng.normal(size=6)
        R = plant.tool_rotation(q)
        r = plant.fk(q)[3:]
        np.testing.assert_allclose(Rotation.from_rotvec(r).as_matrix(), R, atol=1e-14)
        h = 1e-6
        W = (plant.tool_rotation(q + h * qd) - plant.tool_rotation(q - h * qd)) / (2 * h) @ R.T
        np.testing.assert_allclose(plant.jacobian(q)[3:] @ qd, [W[2, 1], W[0, 2], W[1, 0]],
                                   atol=1e-8)
    cases = [rng.normal(size=(4, 6)) for _ in range(30)]
    x = np.zeros(6)
    x[3:] = [np.pi, 0, 0]  # a half turn away from x_d = 0: log at exactly pi
    cases += [np.array([x, rng.normal(size=6), np.zeros(6), rng.normal(size=6)]),
              np.zeros((4, 6)), np.array([x, np.zeros(6), x, np.zeros(6)])]
    # the float build: the double one is CasADi's same algorithm printed in double, and
    # runs in every SIL run below
    cflt = CompiledKernels(ur5, "float", root / "b")
    for args in cases:
        dx, dx_dot = plant.task_error(*args)
        half_turn = abs(np.linalg.norm(dx[3:]) - np.pi) < 1e-3
        for lib, tol in ((cflt, 2e-5),):
            got, got_dot = (g.ravel() for g in lib("task_error", *args))
            bound = tol * max(1.0, np.abs(dx).max())
            if half_turn:  # log E = +-pi a: either sign is the rotation vector; its rate
                # (through J_l^-1(e), odd in e) has no limit there, so only e is compared
                got[3:] = got[3:] if got[3:] @ dx[3:] > 0 else -got[3:]
                assert np.abs(got - dx).max() <= bound, (lib.precision, args, got)
                continue
            assert np.abs(got - dx).max() <= bound, (lib.precision, args, got, dx)
            assert np.abs(got_dot - dx_dot).max() <= tol * max(1.0, np.abs(dx_dot).max()), \
                (lib.precision, args, got_dot, dx_dot)


def test_float_kernels_raise_no_floating_point_exception_where_log_branches(ur5, root):
    """The printed C evaluates both sides of every select: built with FE_INVALID,
    FE_DIVBYZERO and FE_OVERFLOW trapping, the float task_error and fk run on the
    inputs at each branch point (theta = 0, 1e-4, pi/2, pi, ties in the axis choice)."""
    need_tool("gcc", "to build the trap harness")
    pkg = ur5
    harness = root / "trap.c"
    harness.write_text(r'''
#define _GNU_SOURCE
#include <fenv.h>
#include <math.h>
#include <stdio.h>
#include "kernels_float.h"
int main(void) {
  static float w[4096], out1[64], out2[64];
  static long long iw[256];
  const float* arg[16];
  float* res[4] = {out1, out2, 0, 0};
  const float angles[] = {0.0f, 1e-6f, 1e-4f, 1e-2f, 1.5707963f, 3.1415925f, 3.1415927f};
  const float axes[][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.70710678f, 0.70710678f, 0},
                           {0.57735027f, 0.57735027f, 0.57735027f}};
  float x[6] = {0}, xd[6] = {0}, zero[6] = {0}, q[6] = {0}, cs[12];
  int a, b, i, calls = 0;
  feenableexcept(FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW);
  for (a = 0; a < 7; ++a)
    for (b = 0; b < 5; ++b) {
      for (i = 0; i < 3; ++i) { x[3 + i] = angles[a] * axes[b][i]; xd[3 + i] = 0.0f; }
      arg[0] = x; arg[1] = zero; arg[2] = xd; arg[3] = zero;
      ur5_float_task_error(arg, res, (void*)iw, w, 0);
      arg[0] = xd; arg[2] = x;
      ur5_float_task_error(arg, res, (void*)iw, w, 0);
      calls += 2;
    }
  for (a = 0; a < 64; ++a) {  /* joint angles on multiples of pi/2: R has exact zeros */
    for (i = 0; i < 6; ++i) q[i] = (float)(((a >> (i % 3)) & 3) * 1.5707963f);
    for (i = 0; i < 6; ++i) { cs[i] = cosf(q[i]); cs[6 + i] = sinf(q[i]); }
    arg[0] = q; arg[1] = cs; arg[2] = zero;
    ur5_float_fk(arg, res, (void*)iw, w, 0);
    calls += 1;
  }
  printf("%d\n", calls);
  return 0;
}
''')
    exe = root / "trap"
    subprocess.run(["gcc", "-std=c99", "-O1", f"-I{pkg}", str(harness),
                    str(pkg / "kernels_float.c"), "-lm", "-o", str(exe)], check=True)
    done = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, f"a floating-point exception (signal {-done.returncode})"
    assert done.stdout.strip() == str(7 * 5 * 2 + 64)


@pytest.mark.parametrize("stem", ["kernels_float", "controller_float"])
@pytest.mark.parametrize("target", ["host", *sorted(STAND_INS)])
def test_pose_float_build_is_portable_c99(ur5, target, stem):
    """The pose package's float kernels (task_error's branches, atan2f, fmaxf) and its
    controller compile warning-free under the C2000 warning set, on the host and for
    the 16-bit-int stand-ins."""
    src = ur5 / f"{stem}.c"
    if target == "host":
        out = subprocess.run(["gcc", *WARN, str(src)], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr[:2000]
        text = src.read_text()
        assert "double" not in "\n".join(ln for ln in text.splitlines()
                                         if not ln.lstrip().startswith(("/*", "*")))
    else:
        cross_compile(target, src)


def _converged(s: dict, start_rot: float | None = None) -> None:
    """Converging in position and orientation: no divergence, the final errors below
    2 mm and 10 mrad (0.6 deg) and below a third of the run's per-second peaks (the
    estimates start 20 % off, so the error first grows: the peak is that transient)."""
    assert not s["diverged"]["diverged"], s["diverged"]
    pos = [r["position_error"] for r in s["per_second"]]
    rot = [float(np.linalg.norm(r["task_error"][3:])) for r in s["per_second"]]
    assert s["final_position_error"] < min(2e-3, max(pos) / 3), (s["final_position_error"], pos)
    assert s["final_orientation_error"] < min(1e-2, max(rot) / 3), \
        (s["final_orientation_error"], rot)
    if start_rot is not None:
        assert s["final_orientation_error"] < 0.05 * start_rot


def test_ur5_from_its_urdf_holds_its_tool_orientation_with_default_gains(ur5, tmp_path, build):
    """The shipped ur5-pose scenario (gains: auto, 1.5 kg of unknown payload, two lengths
    wrong by 20 %): RV and RVS converge in position and orientation (double SIL, the C
    loop). Started 0.1 rad off in three wrist joints (0.2 rad of orientation error), RV
    converges as well, and the baseline holds the orientation; RVS's transpose loop,
    alpha J^T W dx at the default alpha, saturates the joint torques from there and
    diverges (docs/controllers.md, "Pose task")."""
    pkg = ur5
    plant = _plant(pkg)
    q_path = load_scenario(SCENARIO, load_package(pkg)).q0
    off = _scenario(plant, "ur5", tmp_path, q0=q_path + np.array([0, 0, 0, 0.1, -0.1, 0.1]),
                    name="offset")
    x0 = plant.fk(q_path + np.array([0, 0, 0, 0.1, -0.1, 0.1]))
    start_rot = float(np.linalg.norm(plant.task_error(x0, np.zeros(6), plant.fk(q_path),
                                                      np.zeros(6))[0][3:]))
    assert start_rot > 0.1
    for law in ("rv", "rvs"):
        _converged(simulate(pkg, SCENARIO, law, build_dir=build).summary)
    _converged(simulate(pkg, off, "rv", build_dir=build).summary, start_rot)
    # the baseline (task PD + gravity, no adaptation) controls the orientation rows too:
    # from the same start it holds the tool within a few mrad, its position off by the
    # unknown payload's sag
    base = tmp_path / "offset-baseline.yaml"
    base.write_text(off.read_text().replace("gains: auto", "gains: {baseline: {Kp: [3000, "
                                            "3000, 3000, 100, 100, 100], Kd: [150, 150, "
                                            "150, 5, 5, 5]}}"))
    s = simulate(pkg, base, "baseline", build_dir=build).summary
    assert not s["diverged"]["diverged"] and s["final_position_error"] < 0.02
    assert s["final_orientation_error"] < 0.05 * start_rot, (s["final_orientation_error"],
                                                             start_rot)


def test_ur5_from_its_dh_table_converges_in_pose_with_default_gains(ur5dh, tmp_path, build):
    """The same arm from Universal Robots' DH table (its lengths known here: the URDF
    arm above carries the uncertain ones; a DH arm's a_i adapt like the PUMA's)."""
    pkg = ur5dh
    path = _scenario(_plant(pkg), "ur5dh", tmp_path)
    for law in ("rv", "rvs"):
        _converged(simulate(pkg, path, law, build_dir=build).summary)


def test_float_pil_converges_in_pose_like_double_sil(ur5, tmp_path, build):
    """The host-built float firmware over the pseudo-terminal, the real wire protocol,
    m = 6: the same run as double SIL to float rounding. The run folder keeps the pose
    error dx = [p - p_d; log(R R_d^T)] (not x - x_d) for its figures, the summary the
    orientation error beside the position error, and the one-line result names both."""
    pkg = ur5
    out = tmp_path / "pil"
    res = CliRunner().invoke(hil_run, ["pil", "--robot", str(pkg), "--scenario", str(SCENARIO),
                                       "--controller", "rvs", "--duration", "2",
                                       "--allow-overrun", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "orientation" in res.output and "mrad" in res.output
    pil = json.loads((out / "summary.json").read_text())
    assert pil["mode"] == "pil" and pil["precision"] == "float" and pil["task"] == POSE
    sil = simulate(pkg, SCENARIO, "rvs", duration=2.0, build_dir=build).summary
    assert not pil["diverged"]["diverged"]
    for key in ("final_position_error", "final_orientation_error"):
        assert abs(pil[key] - sil[key]) < 0.02 * sil[key] + 1e-6, (key, pil[key], sil[key])
    dx = np.load(out / "log.npz")["dx"]
    assert dx.shape[1] == 6 and np.all(np.isfinite(dx))
    assert (out / "fig5_task_errors.png").stat().st_size > 0


def test_a_turning_tool_is_tracked(ur5, tmp_path, build):
    """trajectory.spin: R_d(t) = exp(0.3 t [a]x) R_d(0), 1.8 rad over the run, with
    w_d = 0.3 a fed forward: both converge as with the orientation held."""
    pkg = ur5
    plant = _plant(pkg)
    q_path = load_scenario(SCENARIO, load_package(pkg)).q0
    # about joint 6's axis (world), which the held orientation keeps fixed: a turn the
    # wrist can follow all the way (about world z this arm meets a wrist singularity)
    axis = 2.0 * plant.jacobian(q_path)[3:, 5]
    path = _scenario(plant, "ur5", tmp_path, name="spin",
                     spin=f", spin: {{axis: {[float(a) for a in axis]}, rate: 0.3}}")
    sc = load_scenario(path, load_package(pkg))
    x_a, xd_a, _ = sc.trajectory(0.0)
    x_b, _, _ = sc.trajectory(1.0)
    np.testing.assert_allclose(xd_a[3:], 0.15 * axis, atol=1e-12)  # the axis is normalised
    turn = Rotation.from_rotvec(x_b[3:]) * Rotation.from_rotvec(x_a[3:]).inv()
    np.testing.assert_allclose(turn.as_rotvec(), 0.15 * axis, atol=1e-12)
    # RV alone: a spin keeps the run in the per-period loop (the C loop's x_d is a circle
    # with a held orientation), and RVS behaves as with the orientation held
    _converged(simulate(pkg, path, "rv", build_dir=build).summary)


@pytest.mark.parametrize("spin,expected", [
    ("spin: {axis: [0, 0, 0], rate: 0.1}", "trajectory.spin.axis: the axis has no direction"),
    ("spin: {axis: [0, 0, 1], rate: 1.0e3}", "trajectory.spin.rate: must be <= 10"),
    ("spin: {axis: [0, 0, 1], rate: .nan}", "trajectory.spin.rate: expected a finite number"),
    ("spin: {axis: [0, 1], rate: 0.1}", "trajectory.spin.axis: expected a list of 3 numbers"),
    ("spin: {axis: [0, 0, 1]}", "trajectory.spin.rate: required key is missing"),
    ("spin: {axis: [0, 0, 1], rate: 0.1, about: tool}", "trajectory.spin.about: unknown key"),
    ("spin: fast", "trajectory.spin: expected a mapping"),
    ("spin: {}", "trajectory.spin: give axis (a world direction) and rate (rad/s)"),
    ("hold: {y: 0.3, rx: many}", "trajectory.hold.rx: expected a number of radians"),
])
def test_bad_pose_trajectories_are_located(ur5, tmp_path, spin, expected):
    from hil_runner.scenario import ScenarioError

    text = SCENARIO.read_text()
    if spin.startswith("hold"):
        text = text.replace("  hold: {y: 0.30771, rx: 1.01023, ry: 1.64773, rz: 1.81559}",
                            "  " + spin)
    else:
        text = text.replace("  # spin: {axis: [0.78333, 0.62161, 0.0], rate: 0.3}", "  " + spin)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path, load_package(ur5))
    assert expected in str(exc.value) and f"{path}:" in str(exc.value), str(exc.value)


def test_an_on_target_trajectory_cannot_spin(ur5, tmp_path):
    """--on-target-trajectory has the firmware compute a circle with held coordinates; a
    scenario that turns the tool is refused up front (exit 2), not run wrong."""
    path = tmp_path / "spin.yaml"
    path.write_text(SCENARIO.read_text().replace(
        "  # spin: {axis: [0.78333, 0.62161, 0.0], rate: 0.3}",
        "  spin: {axis: [0.78333, 0.62161, 0.0], rate: 0.3}"))
    res = CliRunner().invoke(hil_run, ["pil", "--robot", str(ur5), "--scenario", str(path),
                                       "--on-target-trajectory", "--out",
                                       str(tmp_path / "r")])
    assert res.exit_code == 2 and "trajectory.spin" in res.output, res.output
    assert not (tmp_path / "r").exists()


def test_a_pose_sweep_reports_the_orientation_error(ur5, tmp_path, build):
    """A sweep row of a pose package carries its run's final orientation error, the
    number a single run of the scenario written with the row's values reports (bit for
    bit), and tables.md gives its quantiles beside the position's."""
    from hil_runner.sweep import execute as sw
    from hil_runner.sweep.report import rates, tables

    path = tmp_path / "payload.yaml"
    path.write_text(SCENARIO.read_text().replace("  payload: 2.0", "  payload: 1.0"))
    direct = simulate(ur5, path, "rv", duration=1.0, build_dir=build).summary
    rows = [sw.run_one(sw.Job(sample=0, controller="rv", values=(("payload", value),),
                              seed=0, robot=str(ur5), scenario=str(SCENARIO),
                              precision="double", duration=1.0, tolerance=1e-2,
                              build_dir=str(build)))
            for value in (1.0, 1.5)]
    assert rows[0]["final_orientation_error"] == direct["final_orientation_error"]
    assert rows[0]["final_position_error"] == direct["final_position_error"]
    assert all(0 < r["final_orientation_error"] < 0.05 for r in rows), rows
    meta = {"name": "t", "scenario": "ur5-pose", "robot": "ur5", "completed": 2,
            "planned": 2, "mode": "mc", "seed": 0, "duration": 1.0, "tolerance": 1e-2,
            "vary": ["payload=1:1.5"], "rates": rates(rows, ["rv"])}
    assert meta["rates"]["rv"]["converged"] == 2
    # converged asks the orientation too: under a tolerance no run meets, none is
    strict = sw.run_one(sw.Job(sample=0, controller="rv", values=(("payload", 1.0),),
                               seed=0, robot=str(ur5), scenario=str(SCENARIO),
                               precision="double", duration=1.0, tolerance=1e-2,
                               build_dir=str(build),
                               orientation_tolerance=0.5 * rows[0]["final_orientation_error"]))
    assert strict["status"] == "not converged" and not strict["converged"], strict
    assert strict["final_position_error"] == rows[0]["final_position_error"]
    table = tables(meta)
    assert "orientation p05 / p50 / p95 (mrad)" in table
    median = np.median([r["final_orientation_error"] for r in rows]) * 1e3
    assert f"{median:.4g}" in table.splitlines()[-1]


def test_the_pose_is_the_tip_frames_as_pinocchio_gives_it(ur5):
    """The pose task tracks --tip's frame (tool0), with the fixed joints' rotation from
    the last moving link (wrist_3_link, a quarter turn about x on the UR5) folded in:
    position and orientation equal Pinocchio's tool0 frame on random poses (the URDF
    read by Pinocchio with its pi/2 written to the last bit, as codegen reads it)."""
    pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) is not installed")
    from conftest import snapped_urdf

    model = pin.buildModelFromXML(snapped_urdf(ur5_urdf().read_text()))
    data = model.createData()
    frame = model.getFrameId("tool0")
    plant = _plant(ur5)
    spec = (ur5 / "spec.yaml").read_text()
    assert "rpy: [-pi/2, 0, 0]" in spec  # the tool frame's rotation, written by the reader
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(-2, 2, 6)
        pin.framesForwardKinematics(model, data, q)
        ref = data.oMf[frame]
        assert np.max(np.abs(plant.tool_rotation(q) - ref.rotation)) < 1e-12
        assert np.max(np.abs(plant.fk(q)[:3] - ref.translation)) < 1e-12
