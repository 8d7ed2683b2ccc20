"""The plant's integrator (hil_runner.loop.plant_integration, docs/controllers.md "The
plant"): Butcher's sixth-order tableau satisfies the order conditions and converges at
order 6; in its steps of up to 2.5 ms it is at least as accurate as RK4 in steps of
0.5 ms, on the arms and scenarios we ship; and the rule picks it only where it costs
fewer forward dynamics and the plant is smooth."""

from __future__ import annotations

import copy
from fractions import Fraction as Fr

import numpy as np
import pytest
from conftest import ROOT

from generator.numeric.plant_step import BUTCHER6_A, BUTCHER6_B
from hil_runner.clib import Controller
from hil_runner.cloop import run_c
from hil_runner.loop import MAX_STEP, plant_integration
from hil_runner.package import load_package
from hil_runner.scenario import load_scenario


def test_butcher6_satisfies_the_order_conditions_of_its_quadrature_and_rows():
    """Exact fractions: the rows sum to the nodes c (the usual simplifying assumption),
    and b integrates t^k exactly up to k = 5 (the bushy trees' conditions
    sum b c^k = 1/(k+1)); with sum b_i a_ij c_j = 1/6 and sum b c a c = 1/8 (two of
    the deeper trees). The rest of order 6 is checked by convergence below."""
    c = [sum(row, Fr(0)) for row in BUTCHER6_A]
    assert c == [0, Fr(1, 3), Fr(2, 3), Fr(1, 3), Fr(1, 2), Fr(1, 2), 1]
    for k in range(6):
        assert sum(b * ci ** k for b, ci in zip(BUTCHER6_B, c, strict=True)) == Fr(1, k + 1)
    ac = [sum((a * c[j] for j, a in enumerate(row)), Fr(0)) for row in BUTCHER6_A]
    assert sum(b * x for b, x in zip(BUTCHER6_B, ac, strict=True)) == Fr(1, 6)
    assert sum(b * ci * x for b, ci, x in zip(BUTCHER6_B, c, ac, strict=True)) == Fr(1, 8)


def test_plant_py_sixth_order_step_converges_at_order_six():
    """Halving the step divides the error of one period (planar3, a fast swing from a
    state) by about 2^6 = 64 in RK6 and 2^4 = 16 in RK4: the tableau, as printed
    into plant.py, is the sixth-order method."""
    p = load_package(ROOT / "generated" / "planar3").plant
    x0 = np.array([0.3, -1.1, 0.7, 4.0, -6.0, 5.0])
    tau = np.array([0.2, -0.1, 0.05])
    ts = 0.01
    ref = p.step(x0, tau, ts, substeps=128, order=6)
    for order, rate in ((6, 64), (4, 16)):  # order 5 or 7 would give 32 or 128
        e = [np.abs(p.step(x0, tau, ts, substeps=s, order=order) - ref).max() for s in (4, 8)]
        assert 0.75 * rate < e[0] / e[1] < 1.25 * rate, (order, e)


CASES = [("planar3", "paper", "rv", 0.005), ("planar3", "paper", "rvs", 0.005),
         ("puma560", "puma560-circle", "rv", 0.001), ("puma560", "puma560-circle", "rv", 0.0025),
         ("puma560", "puma560-circle", "rvs", 0.0025)]


@pytest.mark.parametrize("robot,scenario,law,h", CASES,
                         ids=[f"{c[0]}-{c[2]}-{c[3]}" for c in CASES])
def test_rk6_at_its_step_is_at_least_as_accurate_as_rk4_at_half_a_millisecond(
        robot, scenario, law, h):
    """From every state of a closed-loop run, under that period's torque, over h: one
    interval in RK6 steps of <= 2.5 ms and in RK4 steps of <= 0.5 ms, against 64 RK6
    steps (converged to rounding). RK6's error is no larger in q and in q_dot."""
    pkg = load_package(ROOT / "generated" / robot)
    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml", pkg)
    ctrl = Controller(pkg, "double")
    ctrl.init(sc.configs[law])
    log = run_c(pkg, sc, ctrl, min(sc.duration, 3.0))
    p, n = pkg.plant, pkg.n
    X = np.concatenate([log.q, log.q_dot], axis=1)[::4]
    T, dm = log.tau[::4], sc.plant.payload_delta
    ref = p.step(X, T, h, substeps=64, order=6, payload_delta=dm)
    err = {}
    for order in (4, 6):
        steps = int(np.ceil(h / MAX_STEP[order] - 1e-9))
        d = np.abs(p.step(X, T, h, substeps=steps, order=order, payload_delta=dm) - ref)
        err[order] = (d[:, :n].max(), d[:, n:].max())
    assert err[6][0] <= err[4][0] + 1e-15 and err[6][1] <= err[4][1] + 1e-15, err


def _with(pkg, **plant_step):
    other = copy.copy(pkg)
    other.manifest = {**pkg.manifest, "plant_step": {**pkg.manifest["plant_step"], **plant_step}}
    return other


def test_the_rule_takes_the_cheaper_method_and_rk4_for_coulomb_friction():
    smooth = load_package(ROOT / "generated" / "planar3")
    coulomb = load_package(ROOT / "generated" / "scara4")
    assert smooth.manifest["plant_step"]["coulomb_friction"] is False
    assert coulomb.manifest["plant_step"]["coulomb_friction"] is True
    # 7 evaluations per RK6 step, 4 per RK4 step
    assert plant_integration(smooth, 0.005) == (6, 2)      # 14 against 40
    assert plant_integration(smooth, 0.001) == (6, 1)      # 7 against 8
    assert plant_integration(smooth, 0.002) == (6, 1)      # 7 against 16
    assert plant_integration(smooth, 0.0005) == (4, 1)     # 4 against 7
    assert plant_integration(smooth, 0.0051) == (6, 3)
    assert plant_integration(smooth, 1e-4) == (4, 1)
    for ts in (0.005, 0.001, 0.0005):
        assert plant_integration(coulomb, ts) == (4, int(np.ceil(ts / 5e-4 - 1e-9)))
    # a package of an older codegen (no sixth-order kernel, no friction flag): RK4
    parts = {k: v for k, v in smooth.manifest["plant_step"]["parts"].items()
             if k != "substep_rk6"}
    old = _with(smooth, parts=parts)
    del old.manifest["plant_step"]["coulomb_friction"]
    assert plant_integration(old, 0.005) == (4, 10)


def test_the_increment_series_are_cos_and_sin_to_rounding():
    """The series behind the sixth-order kernel's angle addition, on |d| <= 1/16."""
    import casadi as ca

    from generator.numeric.plant_step import INCREMENT_MAX, _cos_sin_small

    d = ca.SX.sym("d")
    f = ca.Function("f", [d], list(_cos_sin_small(d)))
    for v in np.linspace(-INCREMENT_MAX, INCREMENT_MAX, 2001):
        c, s = (float(o) for o in f(v))
        # within one unit in the last place of libm's values
        assert abs(c - np.cos(v)) <= np.spacing(np.cos(v)), v
        assert abs(s - np.sin(v)) <= np.spacing(abs(np.sin(v))) or v == 0, v


def _without_increment_kernel(pkg):
    parts = {k: v for k, v in pkg.manifest["plant_step"]["parts"].items()
             if k != "substep_rk6_inc"}
    return _with(pkg, parts=parts)


def test_the_compiled_plant_takes_the_increment_kernel_only_for_small_increments(tmp_path):
    """The compiled plant's sixth-order step gets its stage cos and sin by angle addition
    while every stage increment is at most INCREMENT_MAX, else the plain kernel: on fast
    states (100-200 rad/s, increments far beyond 1/16 rad) its result is the plain
    kernel's bit for bit; at the paper's speeds it is the plain kernel's and plant.py's
    sixth-order step to rounding, and not bit for bit the plain kernel's (so the
    increment kernel did run)."""
    from hil_runner.clib import PlantStep

    pkg = load_package(ROOT / "generated" / "planar3")
    assert plant_integration(pkg, 0.005) == (6, 2)
    fast, plain = PlantStep(pkg, tmp_path / "a"), PlantStep(_without_increment_kernel(pkg),
                                                           tmp_path / "b")
    rng = np.random.default_rng(5)
    differ = 0
    for speed, same in ((200.0, True), (1.0, False)):
        for _ in range(40):
            signs = rng.choice([-1.0, 1.0], 3)
            state = np.concatenate([rng.uniform(-np.pi, np.pi, 3),
                                    signs * rng.uniform(0.5, 1.0, 3) * speed])
            tau = rng.uniform(-0.3, 0.3, 3)
            a, b = fast(state, tau, 0.005)[0], plain(state, tau, 0.005)[0]
            if same:
                np.testing.assert_array_equal(a, b)
            else:
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * max(1.0, np.abs(b).max()))
                ref = pkg.plant.step(state, tau, 0.005, substeps=2, order=6)
                np.testing.assert_allclose(a, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))
                differ += not np.array_equal(a, b)
    assert differ > 20
