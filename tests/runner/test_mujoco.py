"""The closed loop against MuJoCo (``--plant mujoco``), an engine the derivation did not
make: first that with nothing added it is the generated plant (inverse dynamics on
random states, 10 s closed loops on the UR5 and the Panda; the package's mujoco.xml
against MuJoCo's own reading of the UR5's URDF), then that each item of
``plant.unmodeled`` does to the run what it should (against independent truths: the
model's M with the armature added, the first-order lag's exponential, the spec's
limits, a log shifted by whole samples, a contact force where the tool meets the
table), and the errors: no mujoco installed, bad values, items only MuJoCo models."""

from __future__ import annotations

import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import FALLING_PUMA as FALL
from conftest import ROOT, example_robot_urdf, ur5_pose_package, ur5_urdf

from generator.cli import main as codegen
from hil_runner import runs
from hil_runner.api import simulate
from hil_runner.cli import main as hil_run
from hil_runner.model import load_model
from hil_runner.package import RunnerError, load_package
from hil_runner.scenario import ScenarioError, load_scenario
from hil_runner.scenario.definitions import Contact, Unmodeled

mujoco = pytest.importorskip("mujoco", reason="mujoco (manipgen[mujoco]) is not installed")
from hil_runner.loop.mujoco_plant import MujocoPlant, import_mujoco  # noqa: E402

GENERATED = ROOT / "generated"
PANDA = ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp")
PANDA_Q = [0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8]


@pytest.fixture(scope="module")
def build(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("mj-build")


@pytest.fixture(scope="module")
def panda(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("panda") / "pkg"
    res = CliRunner().invoke(codegen, [str(example_robot_urdf(PANDA[0])), "--base", PANDA[1],
                                       "--tip", PANDA[2], "--precision", "double",
                                       "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


@pytest.fixture(scope="module")
def friction_arm(tmp_path_factory) -> Path:
    """A planar arm with every friction term: viscous, Coulomb as sign on one joint and
    as tanh on the other, torque offsets."""
    text = """name: frarm
convention: planar
gravity: [0, -9.81, 0]
links:
  - {name: l1, joint: revolute, length: 0.3, mass: 1.2, inertia: rod,
     friction: {viscous: 0.3, coulomb: 0.4, offset: 0.05}}
  - {name: l2, joint: revolute, length: 0.25, mass: 0.8, inertia: rod,
     friction: {viscous: 0.2, coulomb: 0.3, offset: -0.02, coulomb_width: 0.05}}
task: [x, y]
"""
    spec = tmp_path_factory.mktemp("frarm") / "frarm.yaml"
    spec.write_text(text)
    out = spec.parent / "pkg"
    res = CliRunner().invoke(codegen, [str(spec), "--precision", "double", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def _packages(request) -> Path:
    name = request.param
    if name in ("planar3", "puma560", "scara4"):
        return GENERATED / name
    return request.getfixturevalue(name)


@pytest.fixture(params=["planar3", "puma560", "scara4", "friction_arm", "panda"])
def package(request) -> Path:
    return _packages(request)


def test_inverse_dynamics_equal_mujocos(package, build):
    """mj_inverse (MuJoCo's recursive Newton-Euler on the package's mujoco.xml, the
    spec's friction as damping and passive forces) equals M q_ddot + C q_dot + G + F of
    the package's plant.py (printed from the SymPy derivation) on random states, to
    1e-10 relative; the tool site is the fk's position."""
    pkg = load_package(package)
    m = pkg.plant
    plant = MujocoPlant(pkg, 0.002, build_dir=build)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(40):
        q, qd, qdd = (rng.uniform(-1.5, 1.5, pkg.n) for _ in range(3))
        ref = m.mass_matrix(q) @ qdd + m.coriolis(q, qd) @ qd + m.gravity(q) + m.friction(qd)
        worst = max(worst, float(np.max(np.abs(plant.inverse(q, qd, qdd) - ref))
                                 / max(1.0, float(np.max(np.abs(ref))))))
    assert worst < 1e-10, worst
    d = plant.data
    d.qpos[:] = q
    mujoco.mj_kinematics(plant.model, d)
    site = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_SITE, "tool")
    task = pkg.manifest["task"]
    x = m.fk(q)
    for i, c in enumerate(task):
        if c in "xyz":
            assert abs(d.site_xpos[site]["xyz".index(c)] - x[i]) < 1e-12, (c, task)


def test_the_mjcf_equals_mujocos_own_reading_of_the_urdf(tmp_path_factory, build):
    """The package's mujoco.xml (written by codegen from the spec it read from the URDF)
    and MuJoCo's own URDF parser on the same file (meshes left out) give the same
    inverse dynamics: the frames, axes and inertias were carried over right."""
    pkg = load_package(ur5_pose_package(tmp_path_factory))
    text = ur5_urdf().read_text()
    text = re.sub(r"<(visual|collision)>.*?</\1>", "", text, flags=re.S)
    theirs = mujoco.MjModel.from_xml_string(text)
    assert theirs.nq == 6
    d = mujoco.MjData(theirs)
    ours = MujocoPlant(pkg, 0.002, build_dir=build)
    ours.payload_delta = -float(pkg.manifest["payload"]["mass"])  # the URDF has none
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(30):
        q, qd, qdd = (rng.uniform(-2, 2, 6) for _ in range(3))
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(theirs, d)
        ref = d.qfrc_inverse.copy()
        worst = max(worst, float(np.max(np.abs(ours.inverse(q, qd, qdd) - ref))
                                 / max(1.0, float(np.max(np.abs(ref))))))
    # the spec snaps the URDF's 1.570796325 to pi/2 (docs/spec.md): 1e-10-sized moves
    assert worst < 1e-9, worst


def _panda_scenario(tmp: Path, model) -> Path:
    x0 = model.fk(np.array(PANDA_Q))
    r = 0.05
    text = f"""name: panda-circle
ts: 0.002
duration: 10.0
trajectory:
  type: circle
  axes: [x, z]
  center: [{x0[0] - r:.6f}, {x0[2]:.6f}]
  radius: {r}
  omega: pi
  hold: {{y: {x0[1]:.6f}}}
initial_state:
  q: ik
  q_guess: {PANDA_Q}
  q_dot: track
estimates:
  a_d: {{scale: 0.8}}
gains: auto
"""
    path = tmp / "panda-circle.yaml"
    path.write_text(text)
    return path


def _closed_loops(robot: Path, scenario: Path, build: Path, controller: str = "rvs"):
    runs_ = {kind: simulate(robot, scenario, controller, plant=kind, build_dir=build)
             for kind in ("c", "mujoco")}
    c, mj = runs_["c"].log, runs_["mujoco"].log
    assert c.steps == mj.steps == int(round(runs_["c"].scenario.duration
                                            / runs_["c"].scenario.ts))
    return (float(np.max(np.abs(c.q - mj.q))), float(np.max(np.abs(c.tau - mj.tau))),
            runs_["mujoco"])


def test_closed_loop_on_mujoco_is_the_generated_plants_ur5(tmp_path_factory, build):
    """10 s of RVS on the UR5's pose task (the shipped ur5-pose scenario, its 2 kg
    payload on MuJoCo's payload body): q within 1e-6 rad of the generated plant's."""
    robot = ur5_pose_package(tmp_path_factory)
    scenario = tmp_path_factory.mktemp("ur5") / "ur5-10s.yaml"
    scenario.write_text((ROOT / "scenarios" / "ur5-pose.yaml").read_text()
                        .replace("duration: 6.0", "duration: 10.0"))
    dq, dtau, mj = _closed_loops(robot, scenario, build)
    assert dq < 1e-6, (dq, dtau)
    assert dtau < 1e-4, (dq, dtau)
    assert not mj.log.diverged and mj.summary["final_position_error"] < 1e-3


def test_closed_loop_on_mujoco_is_the_generated_plants_panda(panda, tmp_path, build):
    """10 s of RVS with gains: auto on the Panda's position circle."""
    scenario = _panda_scenario(tmp_path, load_model(panda, build))
    dq, dtau, mj = _closed_loops(panda, scenario, build)
    assert dq < 1e-6, (dq, dtau)
    assert dtau < 1e-4, (dq, dtau)
    assert not mj.log.diverged


def test_armature_adds_to_the_mass_matrix(build):
    """MuJoCo's joint acceleration with rotor inertia equals (M + diag(armature))^-1
    (tau - C q_dot - G) of the package's own M, C, G: the armature is the inertia it
    says, and the arm accelerates less."""
    pkg = load_package(GENERATED / "puma560")
    m = load_model(GENERATED / "puma560", build)
    arm = np.array([1.0, 2.0, 0.5, 0.1, 0.1, 0.05])
    q, qd = np.array([0.1, 0.8, -0.6, 0.3, 0.4, 0.2]), np.array([0.2, -0.1, 0.3, 0, 0.1, 0])
    tau = np.array([1.0, 30.0, 8.0, 0.5, 0.2, 0.1])
    acc = {}
    for name, u in (("none", Unmodeled()), ("armature", Unmodeled(armature=arm))):
        p = MujocoPlant(pkg, 0.002, u, build_dir=build)
        p.data.qpos[:], p.data.qvel[:], p.data.ctrl[:] = q, qd, tau
        mujoco.mj_forward(p.model, p.data)
        acc[name] = p.data.qacc.copy()
    bias = m.coriolis(q, qd) @ qd + m.gravity(q)
    expect = np.linalg.solve(m.mass(q) + np.diag(arm), tau - bias)
    assert np.max(np.abs(acc["armature"] - expect)) < 1e-9 * max(1, np.max(np.abs(expect)))
    assert np.max(np.abs(acc["none"] - np.linalg.solve(m.mass(q), tau - bias))) < 1e-9
    assert np.linalg.norm(acc["armature"]) < np.linalg.norm(acc["none"])


def test_stops_hold_a_falling_joint(build):
    """The PUMA's elbow driven towards its lower limit by a constant torque: with
    joint_limits: stops it comes to rest at the limit (MuJoCo's soft limit lets it in by
    a little), without them it turns past."""
    pkg = load_package(GENERATED / "puma560")
    lo = pkg.manifest["joints"][2]["position_limits"][0]
    q0 = np.array([0.0, 0.0, lo + 0.3, 0.0, 0.0, 0.0])
    end = {}
    for stops in (False, True):
        p = MujocoPlant(pkg, 0.005, Unmodeled(stops=stops), build_dir=build)
        state = np.concatenate([q0, np.zeros(6)])
        lowest = q0[2]
        for _ in range(400):  # 2 s
            state, _, _ = p(state, np.array([0, 0, -20.0, 0, 0, 0]))
            lowest = min(lowest, state[2])
        end[stops] = lowest
    assert end[False] < lo - 0.2, end  # it fell through where the stop would be
    assert end[True] > lo - 0.05, end  # and the stop held it


def test_actuator_lag_is_a_first_order_filter(build):
    """With actuator_lag T, a torque step reaches tau (1 - exp(-t/T)) after t (the
    filter's own solution, which RK4 at MuJoCo's step follows to ~1e-9)."""
    pkg = load_package(GENERATED / "planar3")
    T, ts = 0.02, 0.005
    p = MujocoPlant(pkg, ts, Unmodeled(actuator_lag=T), build_dir=build)
    tau = np.array([0.5, -0.3, 0.1])
    state = np.zeros(6)
    for k in range(1, 5):
        state, _, _ = p(state, tau)
        assert np.allclose(p.data.act, tau * (1 - np.exp(-k * ts / T)), rtol=1e-8, atol=0)


def _scenario(tmp_path: Path, base: str, extra: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text((ROOT / "scenarios" / base).read_text() + extra)
    return path


def test_a_delay_shifts_what_the_controller_reads(tmp_path, build):
    """plant.unmodeled.delay: k periods. The log's q_sensed (what the controller read)
    is the true q k rows earlier (the first sample before that), on the C plant and on
    MuJoCo alike; the C loop steps aside for it."""
    k = 3
    sc = _scenario(tmp_path, "paper.yaml", f"\nplant:\n  unmodeled:\n    delay: {k}\n")
    for plant in ("c", "mujoco"):
        run = simulate(GENERATED / "planar3", sc, "rvs", plant=plant, duration=1.0,
                       build_dir=build)
        q, seen = run.log.q, run.log.sensed["q_sensed"]
        assert run.summary["loop"] == "python"
        assert np.array_equal(seen[k:], q[:-k]) and np.array_equal(seen[:k], q[[0] * k])


def test_the_table_pushes_back_on_the_tool(tmp_path, build):
    """A table cutting through the paper's circle: the log's contact_force is positive
    where the tool reaches it and zero elsewhere, and the tool does not sink through
    (gravity is -y on this arm: the table faces +y)."""
    pkg = load_package(GENERATED / "planar3")
    sc = load_scenario(ROOT / "scenarios" / "paper.yaml", pkg)
    y = [sc.trajectory(t)[0][1] for t in np.linspace(0, 4, 400)]
    height = min(y) + 0.1 * (max(y) - min(y))  # the circle dips 2.6 mm into it
    radius = 0.005
    path = _scenario(tmp_path, "paper.yaml", "\nplant:\n  unmodeled:\n    contact: "
                     f"{{height: {height}, radius: {radius}}}\n")
    run = simulate(GENERATED / "planar3", path, "rvs", plant="mujoco", duration=2.0,
                   build_dir=build)
    f = run.log.sensed["contact_force"]
    assert np.any(f > 0.1) and np.any(f == 0)
    touching = f > 0
    # the ball's centre is the tool point: it stays about its radius above the table
    assert np.min(run.log.x[touching, 1]) > height + radius - 1e-3
    assert np.all(run.log.x[~touching, 1] > height + radius - 1e-4)


def test_summary_names_the_engine_and_what_was_added(tmp_path):
    sc = _scenario(tmp_path, "paper.yaml", "\nplant:\n  unmodeled:\n    armature: 1.0e-5\n"
                   "    delay: 1\n")
    out = tmp_path / "run"
    res = CliRunner().invoke(hil_run, ["sil", "--scenario", str(sc), "--plant", "mujoco",
                                       "--duration", "1", "--out", str(out), "--figures",
                                       "none", "--quiet"])
    assert res.exit_code == 0, res.output
    import json

    s = json.loads((out / "summary.json").read_text())
    assert s["plant"] == "mujoco" and s["mujoco"]["engine"].startswith("MuJoCo ")
    assert s["mujoco"]["integrator"] == "RK4"
    assert s["mujoco"]["timestep"] * s["mujoco"]["steps_per_period"] == pytest.approx(s["ts"])
    assert s["unmodeled"] == {"armature": [1e-5] * 3, "delay": 1}


def test_engine_only_items_are_refused_on_the_generated_plant(tmp_path):
    sc = _scenario(tmp_path, "paper.yaml", "\nplant:\n  unmodeled:\n    armature: 1.0e-5\n")
    res = CliRunner().invoke(hil_run, ["sil", "--scenario", str(sc), "--duration", "1",
                                       "--out", str(tmp_path / "run"), "--quiet"])
    assert res.exit_code != 0 and "--plant mujoco" in res.output, res.output
    assert "plant.unmodeled.armature" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "run" / "summary.json").exists()


@pytest.mark.parametrize("body,words", [
    ("armature: -1", "plant.unmodeled.armature"),
    ("armature: [1, 2]", "plant.unmodeled.armature"),
    ("damping: .nan", "plant.unmodeled.damping"),
    ("delay: 1.5", "plant.unmodeled.delay"),
    ("delay: -1", "plant.unmodeled.delay"),
    ("joint_limits: hard", "plant.unmodeled.joint_limits"),
    ("actuator_lag: -0.1", "plant.unmodeled.actuator_lag"),
    ("contact: {radius: 0.01}", "plant.unmodeled.contact"),
    ("contact: 0.2", "plant.unmodeled.contact"),
    ("contact: {height: 0.1, radius: 0}", "plant.unmodeled.contact.radius"),
    ("stiction: 1", "stiction"),
])
def test_bad_unmodeled_values_are_refused_with_their_key_and_line(tmp_path, body, words):
    pkg = load_package(GENERATED / "planar3")
    sc = _scenario(tmp_path, "paper.yaml", f"\nplant:\n  unmodeled:\n    {body}\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(sc, pkg)
    text = str(err.value)
    line = len((ROOT / "scenarios" / "paper.yaml").read_text().splitlines()) + 4
    assert words in text and f":{line}" in text, text


def test_without_mujoco_the_error_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    with pytest.raises(RunnerError, match=r"manipgen\[mujoco\]"):
        import_mujoco()
    res = CliRunner().invoke(hil_run, ["sil", "--scenario", "paper", "--plant", "mujoco",
                                       "--duration", "1", "--out", str(tmp_path / "r"),
                                       "--quiet"])
    assert res.exit_code != 0 and "manipgen[mujoco]" in res.output, res.output
    assert "Traceback" not in res.output


def test_the_plant_is_kept_per_unmodeled_set(tmp_path, build):
    """A sweep's worker keeps its plants: one MuJoCo model per distinct plant.unmodeled,
    the same one for runs that share it."""
    pkg = load_package(GENERATED / "planar3")
    sc = load_scenario(ROOT / "scenarios" / "paper.yaml", pkg)
    b = runs.Builds(build)
    one = b.plant(pkg, sc, "mujoco")
    assert b.plant(pkg, sc, "mujoco") is one
    other = replace(sc, plant=replace(sc.plant, unmodeled=Unmodeled(
        contact=Contact(0.0))))
    assert b.plant(pkg, other, "mujoco") is not one


def test_a_sweep_varies_what_the_model_lacks(tmp_path):
    """``sweep --plant mujoco --vary armature_ratio --vary delay``: every run in the
    table with its values; a delay the paper's arm cannot take (6 periods of 5 ms)
    diverges where none converges; keys only MuJoCo models are refused without it."""
    import csv
    import json

    out = tmp_path / "sw"
    res = CliRunner().invoke(hil_run, [
        "sweep", "--scenario", "paper", "--plant", "mujoco", "--controller", "rvs",
        "--vary", "armature_ratio=0,0.05", "--vary", "delay=0,6", "--mode", "grid",
        "--duration", "3", "--tolerance", "0.01", "--workers", "1", "--out", str(out),
        "--figures", "none",
        "--quiet"])
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == 4
    by = {(float(r["armature_ratio"]), float(r["delay"])): r["status"] for r in rows}
    assert by[(0.0, 0.0)] == "converged" and by[(0.0, 6.0)] == "diverged", by
    assert json.loads((out / "sweep.json").read_text())["plant"] == "mujoco"
    res = CliRunner().invoke(hil_run, ["sweep", "--scenario", "paper", "--vary",
                                       "armature=0:0.1", "--out", str(tmp_path / "no")])
    assert res.exit_code != 0 and "--plant mujoco" in res.output, res.output
    assert not (tmp_path / "no").exists()


def test_the_model_apis_plant_takes_mujoco(build):
    """``load_model(...).plant(ts, engine="mujoco")`` steps the same arm as the
    generated plant's (one period from the same state and torque, to 1e-9), and refuses
    what it cannot be asked for."""
    from hil_runner.model import Unmodeled as ModelUnmodeled

    m = load_model(GENERATED / "planar3", build)
    gen, mj = m.plant(0.005), m.plant(0.005, engine="mujoco")
    state, tau = np.array([0.3, -0.5, 0.8, 0.1, 0.0, -0.2]), np.array([0.2, 0.1, -0.05])
    for a, b in zip(gen(state, tau), mj(state, tau), strict=True):
        assert np.max(np.abs(a - b)) < 1e-9
    with pytest.raises(RunnerError, match="engine"):
        m.plant(0.005, engine="bullet")
    with pytest.raises(RunnerError, match="delay"):
        m.plant(0.005, engine="mujoco", unmodeled=ModelUnmodeled(delay=2))
    with pytest.raises(RunnerError, match="mujoco"):
        m.plant(0.005, unmodeled=ModelUnmodeled(armature=0.1))


def test_the_numpy_plant_holds_the_armature_as_mujoco_does(tmp_path, build):
    """plant.unmodeled.armature on --plant python (plant.py adds it to M) and on MuJoCo:
    the same closed loop, to 1e-8 rad over 2 s, and not the loop without it."""
    sc = _scenario(tmp_path, "paper.yaml", "\nplant:\n  unmodeled:\n    armature: "
                   "[2.0e-4, 1.0e-4, 5.0e-5]\n")
    got = {k: simulate(GENERATED / "planar3", sc, "rvs", plant=k, duration=2.0,
                       build_dir=build).log.q for k in ("python", "mujoco")}
    plain = simulate(GENERATED / "planar3", "paper", "rvs", plant="python", duration=2.0,
                     build_dir=build).log.q
    assert np.max(np.abs(got["python"] - got["mujoco"])) < 1e-8
    assert np.max(np.abs(got["python"] - plain)) > 1e-4


def test_extra_damping_and_dry_friction(build):
    """damping: MuJoCo's acceleration is M^-1 (tau - C q_dot - G - F - b q_dot) of the
    package's own terms; frictionloss: a torque below it leaves a joint at rest still,
    one above it moves it (the PUMA's waist, gravity-free about its vertical axis)."""
    pkg = load_package(GENERATED / "puma560")
    m = load_model(GENERATED / "puma560", build)
    b = np.array([3.0, 2.0, 1.0, 0.2, 0.1, 0.05])
    q, qd = np.array([0.1, 0.8, -0.6, 0.3, 0.4, 0.2]), np.array([0.5, -0.4, 0.3, 0.2, -0.1, 0.3])
    tau = np.array([1.0, 30.0, 8.0, 0.5, 0.2, 0.1])
    p = MujocoPlant(pkg, 0.002, Unmodeled(damping=b), build_dir=build)
    p.data.qpos[:], p.data.qvel[:], p.data.ctrl[:] = q, qd, tau
    mujoco.mj_forward(p.model, p.data)
    bias = m.coriolis(q, qd) @ qd + m.gravity(q) + m.friction(qd)
    expect = np.linalg.solve(m.mass(q), tau - bias - b * qd)
    assert np.max(np.abs(p.data.qacc - expect)) < 1e-9 * max(1, np.max(np.abs(expect)))
    loss = np.array([5.0, 0, 0, 0, 0, 0])
    moved = {}
    for push in (4.0, 6.0):  # N m on the waist, against 5 N m of dry friction
        p = MujocoPlant(pkg, 0.002, Unmodeled(frictionloss=loss), build_dir=build)
        q0 = np.array([0.0, 0.5, -0.5, 0.0, 0.0, 0.0])
        hold = m.gravity(q0)  # the other joints held against gravity
        state = np.concatenate([q0, np.zeros(6)])
        for _ in range(250):  # 0.5 s
            state, _, _ = p(state, hold + np.array([push, 0, 0, 0, 0, 0]))
        moved[push] = abs(state[0] - q0[0])
    # MuJoCo's dry friction is a soft constraint: below it the joint creeps, barely
    assert moved[4.0] < 2e-3 and moved[6.0] > 20 * moved[4.0], moved


def test_the_numpy_plant_holds_the_actuator_lag_as_mujoco_does(tmp_path, build):
    """plant.unmodeled.actuator_lag on --plant python (the filter solved exactly over
    each period, seen by every Runge-Kutta stage of steps of T / 4) and on MuJoCo (its
    filter actuator, integrated by RK4 in steps of T / 10): the same closed loop over
    2 s, a hundred times closer to each other than to the loop without the lag. (The
    paper's arm at 5 ms takes a lag of 0.5 ms; 1 ms already diverges.)"""
    sc = _scenario(tmp_path, "paper.yaml", "\nplant:\n  unmodeled:\n    actuator_lag: 5.0e-4\n")
    got = {k: simulate(GENERATED / "planar3", sc, "rvs", plant=k, duration=2.0,
                       build_dir=build).log.q for k in ("python", "mujoco")}
    plain = simulate(GENERATED / "planar3", "paper", "rvs", plant="python", duration=2.0,
                     build_dir=build).log.q
    apart = float(np.max(np.abs(got["python"] - got["mujoco"])))
    assert apart < 5e-6 and float(np.max(np.abs(got["python"] - plain))) > 100 * apart




def test_a_joint_past_its_limits_is_said_and_stops_hold_it(tmp_path):
    """The PUMA with no gravity compensation falls: on the generated plant the elbow
    turns far past its limit and the run says so (console and summary.json), naming the
    joint, when and how far; on MuJoCo with stops every joint stays at its limits."""
    import json

    sc = tmp_path / "fall.yaml"
    sc.write_text(FALL)
    res = CliRunner().invoke(hil_run, ["sil", "--robot", str(GENERATED / "puma560"),
                                       "--scenario", str(sc), "--controller", "rv", "--out",
                                       str(tmp_path / "c"), "--figures", "none", "--quiet"])
    assert res.exit_code == 0, res.output
    said = [w for w in json.loads((tmp_path / "c" / "summary.json").read_text())["warnings"]
            if "left its position limits" in w]
    assert any(w.startswith("joint elbow left its position limits [-3.927, 0.7854] rad")
               for w in said), said
    assert all(w in res.output for w in said)
    (tmp_path / "stops.yaml").write_text(FALL + "plant: {unmodeled: {joint_limits: stops}}\n")
    run = simulate(GENERATED / "puma560", tmp_path / "stops.yaml", "rv", plant="mujoco")
    lim = np.array([j["position_limits"] for j in run.package.manifest["joints"]])
    assert np.all(run.log.q > lim[:, 0] - 0.05) and np.all(run.log.q < lim[:, 1] + 0.05)
    assert not [w for w in run.summary["warnings"] if "left its position limits" in w]
