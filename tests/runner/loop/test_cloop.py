"""The closed loop in C (hil_runner/loop/c/sil_loop.c) against the Python loop: the same
numbers bit for bit, for both controllers, both builds, an arm with m < n, a diverging
and a blowing-up run; and the CLI picks it where it covers the run."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT, blow_up_scenario

from hil_runner.bind import Controller, PlantStep
from hil_runner.cli import main
from hil_runner.loop.cloop import covers, run_c
from hil_runner.loop.pyloop import run
from hil_runner.package import load_package
from hil_runner.scenario import load_scenario

CASES = [("planar3", "paper", "rv", "double"), ("planar3", "paper", "rvs", "float"),
         ("planar3", "paper", "baseline", "double"), ("planar3", "paper-literal", "rv", "double"),
         ("scara4", "scara4-circle", "rv", "double"), ("scara4", "scara4-circle", "rvs", "float"),
         ("puma560", "puma560-circle", "rv", "double")]


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    """One build folder for the module: the libraries are cached by their sources and
    flags, so each is compiled once, not once per test (the PUMA's plant takes seconds)."""
    return tmp_path_factory.mktemp("build")


def _same_in_both_loops(pkg, sc, law, precision, duration, build_dir):
    """Runs the scenario in the Python loop and in the C loop and checks that the two
    logs, their decimation and statistics included, are equal bit for bit; the C log."""
    logs = []
    for use_c in (False, True):
        ctrl = Controller(pkg, precision, build_dir)
        assert ctrl.init(sc.configs[law]) == 0
        logs.append(run_c(pkg, sc, ctrl, duration, build_dir=build_dir) if use_c else
                    run(pkg, sc, ctrl, PlantStep(pkg, sc.ts, build_dir, sc.plant.payload_delta),
                        duration))
    b, a = logs
    assert a.steps == b.steps and a.diverged == b.diverged
    assert a.diverged_reason == b.diverged_reason and a.stride == b.stride
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(value, b.arrays()[key], err_msg=key)
    assert a.stats == b.stats
    return a


@pytest.mark.parametrize("robot,scenario,law,precision", CASES,
                         ids=["-".join(c) for c in CASES])
def test_c_loop_equals_python_loop_bit_for_bit(robot, scenario, law, precision, build):
    pkg = load_package(ROOT / "generated" / robot)
    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml", pkg)
    duration = min(sc.duration, 3.0)
    assert covers(pkg, sc, duration, "c")
    _same_in_both_loops(pkg, sc, law, precision, duration, build)


LONG = [("paper", "rv", "double", 30.0, 3000), ("paper", "rvs", "float", 30.0, 3000),
        ("paper-literal", "rv", "double", 5.0, 10)]


@pytest.mark.parametrize("scenario,law,precision,duration,long_steps", LONG,
                         ids=[f"{c[0]}-{c[1]}-{c[2]}" for c in LONG])
def test_a_long_run_in_c_logs_and_counts_as_the_python_loop(scenario, law, precision,
                                                            duration, long_steps, build,
                                                            monkeypatch):
    """Past LONG_RUN_STEPS the log keeps a head, every stride-th step and a ring of the
    tail, and the whole-run statistics are summed step by step; the C loop hands its
    chunks of rows to the same recorder, so its log and statistics are the Python loop's
    bit for bit (here with the limit and the head/tail lowered, so the run crosses every
    boundary: head, chunks, ring; and a run that diverges inside the head)."""
    from hil_runner.loop import record as loop

    monkeypatch.setattr(loop, "LONG_RUN_STEPS", long_steps)
    monkeypatch.setattr(loop, "HEAD_SECONDS", 1.0)
    monkeypatch.setattr(loop, "TAIL_SECONDS", 1.3)
    pkg = load_package(ROOT / "generated" / "planar3")
    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml", pkg)
    a = _same_in_both_loops(pkg, sc, law, precision, duration, build)
    if not a.diverged:  # decimated: far fewer rows than steps, the last step kept
        assert a.stride > 1 and len(a.t) < a.steps / 5 and a.step[-1] == a.steps - 1


def test_c_loop_stops_a_blown_up_run_like_the_python_loop(tmp_path, build):
    path = blow_up_scenario(tmp_path)
    pkg = load_package(ROOT / "generated" / "planar3")
    sc = load_scenario(path, pkg)
    logs = []
    for use_c in (False, True):
        ctrl = Controller(pkg, "double", build)
        ctrl.init(sc.configs["rv"])
        logs.append(run_c(pkg, sc, ctrl, sc.duration, build_dir=build) if use_c else
                    run(pkg, sc, ctrl, PlantStep(pkg, sc.ts, build), sc.duration))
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


def test_the_rk4_substep_rule_is_as_accurate_as_ten_substeps():
    """RK4 in steps of at most 0.5 ms (loop.plant_substeps) against 10 steps per period:
    over 0.25 s of the PUMA scenario's own torques at 1 kHz, open loop, plant.py with 2 or
    10 RK4 steps ends within 1e-9 rad in q and 1e-8 rad/s in q_dot (the light wrist is
    the worst), far below any encoder's resolution."""
    from hil_runner.bind.substeps import plant_integration, plant_substeps

    pkg = load_package(ROOT / "generated" / "puma560")
    sc = load_scenario(ROOT / "scenarios" / "puma560-circle.yaml", pkg)
    assert plant_substeps(sc.ts) == 2 and plant_substeps(0.005) == 10
    assert plant_substeps(1e-4) == 1 and plant_substeps(0.0051) == 11
    ctrl = Controller(pkg, "double")
    ctrl.init(sc.configs["rv"])
    log = run(pkg, sc, ctrl, PlantStep(pkg, sc.ts), 0.25)
    p, n = pkg.plant, pkg.n
    a = b = c = np.concatenate([sc.q0, sc.q_dot0])
    order, substeps = plant_integration(pkg, sc.ts)
    for tau in log.tau[:-1]:
        a = p.step(a, tau, sc.ts, substeps=2)
        b = p.step(b, tau, sc.ts, substeps=10)
        c = p.step(c, tau, sc.ts, substeps=substeps, order=order)
    assert np.abs(a[:n] - b[:n]).max() < 1e-9 and np.abs(a[n:] - b[n:]).max() < 1e-8
    # the rule's own method (Dormand and Prince's fifth order here) is as close to 10
    # RK4 steps
    assert np.abs(c[:n] - b[:n]).max() < 1e-9 and np.abs(c[n:] - b[n:]).max() < 1e-8
    # and the compiled plant (LDL^T solve) is plant.py's (numpy solve) to rounding
    compiled = np.concatenate([log.q[-1], log.q_dot[-1]])
    assert np.abs(compiled - c).max() < 1e-10


def test_with_coulomb_friction_the_substep_shows_only_in_the_closed_loop_error_digits():
    """Coulomb friction (sign(q_dot)) is discontinuous, so any fixed-step integrator
    resolves its zero crossings at the substep: the SCARA's light tool roll chatters
    differently at 0.5 and 0.1 ms. In closed loop that moves the error by well under 5 %
    (docs/controllers.md, "The plant")."""
    pkg = load_package(ROOT / "generated" / "scara4")
    sc = load_scenario(ROOT / "scenarios" / "scara4-circle.yaml", pkg)
    p = pkg.plant
    errors = []
    for substeps in (2, 10):
        class Plant:  # plant.py's RK4 in ``substeps`` steps per period
            def __call__(self, state, tau, substeps=substeps):
                nxt = p.step(state, tau, sc.ts, substeps=substeps)
                return nxt, p.fk(nxt[:p.N]), p.jacobian(nxt[:p.N]) @ nxt[p.N:]

            def sense(self, state):
                return state, p.fk(state[:p.N]), p.jacobian(state[:p.N]) @ state[p.N:]

        plant = Plant()
        ctrl = Controller(pkg, "double")
        ctrl.init(sc.configs["rv"])
        log = run(pkg, sc, ctrl, plant, 2.0)
        errors.append(log.stats["mean_position_error"])
    assert errors[0] > 0 and abs(errors[0] - errors[1]) < 0.05 * errors[1]
