"""The plant's integrators (hil_runner.bind.substeps, docs/controllers.md "The
plant"): the tableaus satisfy their order conditions and converge at their orders; the
fifth- and sixth-order methods in their steps (<= 1.25 ms, <= 2.5 ms) are at least as
accurate as RK4 in steps of 0.5 ms, on the arms and scenarios we ship; and the rule picks
a method only where it costs the fewest forward dynamics and the plant is smooth."""

from __future__ import annotations

import copy
from fractions import Fraction as Fr

import numpy as np
import pytest
from conftest import ROOT

from contract.integration import BY_ORDER, METHODS
from hil_runner.bind import Controller
from hil_runner.bind.substeps import plant_integration, stated_methods
from hil_runner.loop.cloop import run_c
from hil_runner.package import load_package
from hil_runner.scenario import load_scenario

# Butcher's rooted trees up to order 5 that the tests below check beyond the bushy ones,
# as (order, sum over b_i x_i, exact value) with x from the nodes c and A
_TREES = {
    3: [("b a c", Fr(1, 6))],
    4: [("b c a c", Fr(1, 8)), ("b a c2", Fr(1, 12)), ("b a a c", Fr(1, 24))],
    5: [("b c2 a c", Fr(1, 10)), ("b c a c2", Fr(1, 15)), ("b c a a c", Fr(1, 30)),
        ("b (a c)2", Fr(1, 20)), ("b a c3", Fr(1, 20)), ("b a c a c", Fr(1, 40)),
        ("b a a c2", Fr(1, 60)), ("b a a a c", Fr(1, 120))],
}


@pytest.mark.parametrize("method", METHODS, ids=[m.part for m in METHODS])
def test_each_tableau_satisfies_its_order_conditions(method):
    """Exact fractions: the rows sum to the nodes c, b integrates t^k exactly for
    k < order (the bushy trees, sum b c^k = 1/(k+1)), and every other tree of order
    <= min(order, 5) holds (Butcher's conditions). Order 6's remaining trees are
    checked by the convergence rate below."""
    A = [list(row) + [Fr(0)] * (method.stages - len(row)) for row in method.A]
    b, s = list(method.b), method.stages
    c = [sum(row, Fr(0)) for row in A]

    def a(x):  # (A x)_i
        return [sum((A[i][j] * x[j] for j in range(s)), Fr(0)) for i in range(s)]

    def dot(x):
        return sum((bi * xi for bi, xi in zip(b, x, strict=True)), Fr(0))

    def times(x, y):
        return [xi * yi for xi, yi in zip(x, y, strict=True)]

    c2, c3 = times(c, c), times(times(c, c), c)
    ac, ac2 = a(c), a(c2)
    terms = {"b a c": ac, "b c a c": times(c, ac), "b a c2": ac2, "b a a c": a(ac),
             "b c2 a c": times(c2, ac), "b c a c2": times(c, ac2), "b c a a c": times(c, a(ac)),
             "b (a c)2": times(ac, ac), "b a c3": a(c3), "b a c a c": a(times(c, ac)),
             "b a a c2": a(ac2), "b a a a c": a(a(ac))}
    for k in range(method.order):
        assert dot([ci ** k for ci in c]) == Fr(1, k + 1), (method.part, k)
    for order, trees in _TREES.items():
        if order <= method.order:
            for name, value in trees:
                assert dot(terms[name]) == value, (method.part, name)
    # every shipped package states this method as the table has it, and the runner
    # reads it from there
    for robot in ("planar3", "puma560", "scara4"):
        pkg = load_package(ROOT / "generated" / robot)
        entry = pkg.manifest["plant_step"]["parts"][method.part]
        assert (entry["order"], entry["stages"]) == (method.order, method.stages)
        assert stated_methods(pkg)[method.order] == method.stages


def test_plant_py_steps_converge_at_their_orders():
    """Halving the step divides the error of one period (planar3, a fast swing from a
    state) by about 2^p for the method of order p: the tableaus, as printed into
    plant.py, are the methods of orders 4, 5 and 6."""
    p = load_package(ROOT / "generated" / "planar3").plant
    x0 = np.array([0.3, -1.1, 0.7, 4.0, -6.0, 5.0])
    tau = np.array([0.2, -0.1, 0.05])
    ts = 0.01
    ref = p.step(x0, tau, ts, substeps=128, order=6)
    for order in (4, 5, 6):  # the next order up or down would be off by a factor of 2
        rate = 2 ** order
        e = [np.abs(p.step(x0, tau, ts, substeps=s, order=order) - ref).max() for s in (4, 8)]
        assert 0.75 * rate < e[0] / e[1] < 1.25 * rate, (order, e)


CASES = [("planar3", "paper", "rv", 0.005), ("planar3", "paper", "rvs", 0.005),
         ("puma560", "puma560-circle", "rv", 0.001), ("puma560", "puma560-circle", "rv", 0.0025),
         ("puma560", "puma560-circle", "rvs", 0.0025)]


@pytest.mark.parametrize("robot,scenario,law,h", CASES,
                         ids=[f"{c[0]}-{c[2]}-{c[3]}" for c in CASES])
def test_the_higher_orders_at_their_steps_are_at_least_as_accurate_as_rk4_at_half_a_ms(
        robot, scenario, law, h):
    """From every state of a closed-loop run, under that period's torque, over h: one
    interval in steps of each method's max_step, against 64 RK6 steps (converged to
    rounding). The fifth- and sixth-order methods' errors are no larger than RK4's in
    steps of <= 0.5 ms, in q and in q_dot."""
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
    for order in (4, 5, 6):
        steps = int(np.ceil(h / BY_ORDER[order].max_step - 1e-9))
        d = np.abs(p.step(X, T, h, substeps=steps, order=order, payload_delta=dm) - ref)
        err[order] = (d[:, :n].max(), d[:, n:].max())
    for order in (5, 6):
        assert err[order][0] <= err[4][0] + 1e-15 and err[order][1] <= err[4][1] + 1e-15, err


def _with(pkg, **plant_step):
    other = copy.copy(pkg)
    other.manifest = {**pkg.manifest, "plant_step": {**pkg.manifest["plant_step"], **plant_step}}
    return other


def _without(pkg, *parts):
    kept = {k: v for k, v in pkg.manifest["plant_step"]["parts"].items() if k not in parts}
    return _with(pkg, parts=kept)


def test_the_rule_takes_the_cheapest_method_and_rk4_for_coulomb_friction():
    smooth = load_package(ROOT / "generated" / "planar3")
    coulomb = load_package(ROOT / "generated" / "scara4")
    assert smooth.manifest["plant_step"]["coulomb_friction"] is False
    assert coulomb.manifest["plant_step"]["coulomb_friction"] is True
    # forward dynamics per period: 4 per RK4 step, 6 per fifth-order, 7 per sixth-order
    assert plant_integration(smooth, 0.005) == (6, 2)      # 14 against 24 and 40
    assert plant_integration(smooth, 0.001) == (5, 1)      # 6 against 7 and 8
    assert plant_integration(smooth, 0.00125) == (5, 1)    # 6 against 7 and 12
    assert plant_integration(smooth, 0.002) == (6, 1)      # 7 against 12 and 16
    assert plant_integration(smooth, 0.0005) == (4, 1)     # 4 against 6 and 7
    assert plant_integration(smooth, 0.0051) == (6, 3)     # 21 against 30 and 44
    assert plant_integration(smooth, 1e-4) == (4, 1)
    for ts in (0.005, 0.001, 0.0005):
        assert plant_integration(coulomb, ts) == (4, int(np.ceil(ts / 5e-4 - 1e-9)))
    # the rule chooses among the methods a package states, RK4 always
    assert plant_integration(_without(smooth, "substep_rk5"), 0.001) == (6, 1)
    assert plant_integration(_without(smooth, "substep_rk5", "substep_rk6"), 0.005) == (4, 10)


def test_the_increment_series_are_cos_and_sin_to_rounding():
    """The series behind the stage loop's angle addition (plant_step.cos_sin_small, in
    the order of operations the C prints), on |d| <= 1/16."""
    from generator.numeric.plant_step import INCREMENT_MAX, cos_sin_small

    for v in np.linspace(-INCREMENT_MAX, INCREMENT_MAX, 2001):
        c, s = cos_sin_small(float(v))
        # within one unit in the last place of libm's values
        assert abs(c - np.cos(v)) <= np.spacing(np.cos(v)), v
        assert abs(s - np.sin(v)) <= np.spacing(abs(np.sin(v))) or v == 0, v


def test_the_compiled_plant_takes_the_series_only_for_small_increments(tmp_path, monkeypatch):
    """The compiled plant's stage cos and sin come by angle addition while a stage
    increment is at most the bound, else from libm. Against builds with the bound at 0
    (libm at every stage) and at 1e300 (the series at every stage): at the paper's
    speeds it equals the libm build and plant.py to rounding, and not bit for bit (so
    the series ran); on fast states (100-200 rad/s, increments far beyond 1/16 rad) it
    still equals the libm build to rounding, where the series everywhere is off by
    far more (so libm ran)."""
    import hil_runner.bind.plant as clib

    pkg = load_package(ROOT / "generated" / "planar3")
    assert plant_integration(pkg, 0.005) == (6, 2)
    standard = clib.plant_cflags
    plants = {"default": clib.PlantStep(pkg, 0.005, tmp_path / "default")}
    for name, bound in (("libm", "0.0"), ("series", "1e300")):
        monkeypatch.setattr(clib, "plant_cflags",
                            lambda p, b=bound: [*standard(p), f"-DPLANT_INCREMENT_MAX={b}"])
        plants[name] = clib.PlantStep(pkg, 0.005, tmp_path / name)
    rng = np.random.default_rng(5)
    differ, series_off = 0, 0.0
    for speed in (200.0, 1.0):
        for _ in range(40):
            signs = rng.choice([-1.0, 1.0], 3)
            state = np.concatenate([rng.uniform(-np.pi, np.pi, 3),
                                    signs * rng.uniform(0.5, 1.0, 3) * speed])
            tau = rng.uniform(-0.3, 0.3, 3)
            out = {k: p(state, tau)[0] for k, p in plants.items()}
            scale = max(1.0, np.abs(out["libm"]).max())
            np.testing.assert_allclose(out["default"], out["libm"], rtol=0, atol=1e-13 * scale)
            if speed > 1.0:
                series_off = max(series_off,
                                 np.abs(out["series"] - out["libm"]).max() / scale)
                continue
            ref = pkg.plant.step(state, tau, 0.005, substeps=2, order=6)
            np.testing.assert_allclose(out["default"], ref, rtol=0,
                                       atol=1e-12 * max(1.0, np.abs(ref).max()))
            differ += not np.array_equal(out["default"], out["libm"])
    assert differ > 20
    assert series_off > 1e-10, series_off


@pytest.mark.parametrize("robot", ["planar3", "scara4", "puma560"])
def test_the_packages_advance_takes_the_runners_rule(robot, tmp_path):
    """<robot>_plant_advance (generated C, the one 'advance a period' the SIL loop, the
    plant binding and the FMU call) takes the method and steps plant_integration names
    (a step of zero length: RK4 once), and equals plant.py's step with them; a period
    outside [0, MAX_PERIOD] s or NaN is refused, not run (5e6 s never returned)."""
    from contract.integration import MAX_PERIOD
    from hil_runner.bind.plant import PlantStep
    from hil_runner.package import RunnerError

    pkg = load_package(ROOT / "generated" / robot)
    plant = PlantStep(pkg, 0.005, tmp_path)
    rng = np.random.default_rng(8)
    for ts in (0.0, 1e-4, 5e-4, 0.001, 0.00125, 0.002, 0.0025, 0.005, 0.0051, 0.02, 1.0):
        state = np.concatenate([rng.uniform(-1, 1, pkg.n), rng.uniform(-0.5, 0.5, pkg.n)])
        tau = rng.uniform(-1, 1, pkg.n)
        nxt, x, x_dot = plant._step(state, tau, ts)
        order, steps = plant_integration(pkg, ts) if ts > 0 else (4, 1)
        assert plant.taken() == (order, steps), ts
        ref = pkg.plant.step(state, tau, ts, substeps=steps, order=order)
        np.testing.assert_allclose(nxt, ref, rtol=0, atol=1e-11 * max(1.0, np.abs(ref).max()))
        np.testing.assert_allclose(x, pkg.plant.fk(nxt[:pkg.n]), rtol=0, atol=1e-12)
    state, tau = np.zeros(2 * pkg.n), np.zeros(pkg.n)
    for ts in (-1e-3, float("nan"), 2 * MAX_PERIOD, 5e6):
        with pytest.raises(RunnerError, match="not one the plant steps"):
            plant._step(state, tau, ts)


def _wrist_spec(name: str, gravity: str, wrist: str) -> str:
    """A planar two-link arm: a 0.4 m upper link and the wrist ``wrist`` (a flow map)."""
    return f"""name: {name}
convention: planar
gravity: {gravity}
links:
  - {{name: l1, joint: revolute, length: 0.4, mass: 2.0, inertia: rod,
     friction: {{viscous: 0.1}}}}
  - {{name: l2, joint: revolute, {wrist}}}
task: [x, y]
"""


STIFF_SPEC = _wrist_spec("stiffwrist", "[0, -9.81, 0]", "length: 0.05, mass: 0.05, inertia: "
                         "rod, friction: {viscous: 2.0, coulomb: 0.5}")


def test_stiff_friction_shortens_the_plant_step(tmp_path):
    """A wrist whose viscous friction dwarfs its inertia (2 N m s/rad on 0.05 kg at
    5 cm: its velocity decays at thousands per second) made RK4 in 0.5 ms steps blow up
    in two periods (found on the xArm7). The package states the longest stable step,
    2 over the fastest decay, which numpy's eigenvalues of M(q)^-1 B from plant.py (its
    SymPy-printed mass matrix, not the CasADi kernel the generator used) give within
    the poses sampled; the C plant and the runner's rule both take that many steps,
    which decay the wrist's velocity where the method's own steps make it explode."""
    from click.testing import CliRunner

    from generator.cli import main as codegen
    from hil_runner.bind.plant import PlantStep

    spec = tmp_path / "stiffwrist.yaml"
    spec.write_text(STIFF_SPEC)
    out = tmp_path / "stiffwrist"
    r = CliRunner().invoke(codegen, [str(spec), "--out", str(out)])
    assert r.exit_code == 0, r.output
    pkg = load_package(out)
    stiff = pkg.manifest["plant_step"]["stiff_max_step"]
    B = np.diag([0.1, 2.0])
    rng = np.random.default_rng(1)
    decay = [np.max(np.linalg.eigvals(np.linalg.solve(pkg.plant.mass_matrix(q), B)).real)
             for q in [np.zeros(2)] + [rng.uniform(-np.pi, np.pi, 2) for _ in range(200)]]
    assert 2.0 / max(decay) <= stiff * 1.05 and stiff <= 2.0 / min(decay)
    assert stiff < BY_ORDER[4].max_step / 2  # the point: the method's own step is unstable
    plant = PlantStep(pkg, 0.005, tmp_path / "b")
    order, steps = plant_integration(pkg, 0.005)
    assert steps >= 0.005 / stiff and order == 4  # Coulomb friction: RK4
    state = np.array([0.3, -0.2, 0.5, 4.0])
    nxt, _, _ = plant._step(state, np.zeros(2), 0.005)
    assert plant.taken() == (order, steps)
    np.testing.assert_allclose(nxt, pkg.plant.step(state, np.zeros(2), 0.005, substeps=steps,
                                                   order=order), rtol=0, atol=1e-11)
    # the method's own step on the same state: the wrist's velocity explodes
    wild = pkg.plant.step(state, np.zeros(2), 0.005, substeps=10, order=4)
    assert not np.all(np.abs(wild) < 1e3)
    assert np.all(np.isfinite(nxt)) and abs(nxt[3]) < abs(state[3])


TINY_WRIST = _wrist_spec("tinywrist", "[0, 0, 0]", "length: 0.02, mass: 0.005, inertia: rod, "
                        "friction: {viscous: 0.01, coulomb: 0.5}")


def test_a_coulomb_friction_the_plant_cannot_hold_at_rest_is_said(tmp_path):
    """The TIAGo's arm_7_joint (1 N m of Coulomb friction on 4e-6 kg m^2) spun at 1.98
    rad/s under no torque in the generated plant: one explicit step's Coulomb change of
    speed from rest, h c (M^-1)_jj, was 2 rad/s, and RK4's stages, flipping sign(q_dot),
    settle at a spurious speed of that size. codegen now states that change per joint
    where it is over a tenth of the joint's speeds (here l2's, checked against numpy's
    inverse of plant.py's own mass matrix over many poses) and warns; what it warns of
    holds: from 0.01 rad/s with no torque (it should stop) and under 0.2 N m from rest
    (under the 0.5 N m of Coulomb: it should stay) the wrist spins near that speed. The
    shipped SCARA's Coulomb friction is resolved: nothing said. The excitation's
    closed-loop check leaves such a joint's speed out, saying so."""
    from click.testing import CliRunner

    from generator.cli import main as codegen
    from hil_runner.bind.plant import PlantStep
    from hil_runner.identify.excite_check import Tracked

    spec = tmp_path / "tinywrist.yaml"
    spec.write_text(TINY_WRIST)
    out = tmp_path / "tinywrist"
    r = CliRunner().invoke(codegen, [str(spec), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "warning: l2's Coulomb friction over its inertia" in r.output
    pkg = load_package(out)
    ps = pkg.manifest["plant_step"]
    h = min(BY_ORDER[4].max_step, ps["stiff_max_step"])
    rng = np.random.default_rng(2)
    coulomb = 0.5  # l2's, N m
    jumps = [h * coulomb * np.linalg.inv(pkg.plant.mass_matrix(q))[1, 1]
             for q in [np.zeros(2)] + [rng.uniform(-np.pi, np.pi, 2) for _ in range(300)]]
    said = ps["coulomb_unresolved"]["l2"]
    assert list(ps["coulomb_unresolved"]) == ["l2"]
    assert jumps[0] <= said * (1 + 1e-6) and said <= max(jumps) * (1 + 1e-6)
    plant = PlantStep(pkg, 0.005, tmp_path / "b")
    drift, _, _ = plant._step(np.array([0.3, -0.2, 0.0, 0.01]), np.zeros(2), 0.005)
    stuck, _, _ = plant._step(np.array([0.3, -0.2, 0.0, 0.0]), np.array([0.0, 0.2]), 0.005)
    assert abs(drift[3]) > 0.3 * said and abs(stuck[3]) > 0.3 * said
    shipped = load_package(ROOT / "generated" / "scara4").manifest["plant_step"]
    assert shipped["coulomb_friction"] and shipped["coulomb_unresolved"] == {}
    tracked = Tracked("rv", False, "", 1e-3, 0, np.array([0.5, drift[3]]))
    limits, names = np.array([2.0, 2.0]), pkg.joint_names
    assert tracked.too_fast(limits, names) != ""
    assert tracked.too_fast(limits, names, ps["coulomb_unresolved"]) == ""
    assert "l2" in tracked.unchecked(limits, names, ps["coulomb_unresolved"])
