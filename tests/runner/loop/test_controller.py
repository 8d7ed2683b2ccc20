"""The generated controllers (C, via ctypes) against the numpy oracle, and their safety.

Truths: hil_runner.loop.reference (numpy, written from docs/controllers.md, model terms from
plant.py's SymPy printer rather than CasADi); plant.gravity for the safe torque;
the closed-loop identity of eq. 13; limits and boxes checked on the outputs.
"""

from __future__ import annotations

import dataclasses
import subprocess

import numpy as np
import pytest
from conftest import ROOT, call

from hil_runner.bind import Controller, PlantStep
from hil_runner.loop.pyloop import PythonPlant, run
from hil_runner.loop.reference import FAULT, ReferenceController
from hil_runner.package import load_package
from hil_runner.scenario import load_scenario

PAPER = ROOT / "scenarios" / "paper.yaml"


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


@pytest.fixture(scope="module")
def pkg():
    return load_package(ROOT / "generated" / "planar3")


@pytest.fixture(scope="module")
def scenario(pkg):
    return load_scenario(PAPER, pkg)


class Lockstep:
    """Steps the C controller and the oracle on the same measurements; the C drives."""

    def __init__(self, c, ref):
        self.c, self.ref = c, ref
        self.tau_err = 0.0
        self.est_err = 0.0
        self.flag_mismatch = []

    def step(self, *signals):
        tau_c, f_c = self.c.step(*signals)
        tau_r, f_r = self.ref.step(*signals)
        self.tau_err = max(self.tau_err, float(np.max(np.abs(tau_c - tau_r))
                                                / max(1e-3, np.max(np.abs(tau_r)))))
        for name in ("a_d_hat", "a_k_hat", "s", "q_dot_r", "q_ddot_r"):
            a, b = self.c.read(name), self.ref.read(name)
            scale = max(1e-9, float(np.max(np.abs(b))))
            self.est_err = max(self.est_err, float(np.max(np.abs(a - b))) / scale)
        if f_c != f_r:
            self.flag_mismatch.append((signals[0], f_c, f_r))
        return tau_c, f_c

    def snapshot(self):
        return self.c.snapshot()


@pytest.mark.parametrize("kind", ["rv", "rvs", "baseline"])
def test_c_double_equals_numpy_oracle_over_the_paper_run(pkg, scenario, build, kind):
    c = Controller(pkg, "double", build)
    assert c.init(scenario.configs[kind]) == 0
    both = Lockstep(c, ReferenceController(pkg.plant, scenario.configs[kind]))
    log = run(pkg, scenario, both, PlantStep(pkg, scenario.ts, build), scenario.duration)
    assert log.steps == 2000 and not log.diverged
    assert both.tau_err < 1e-9, both.tau_err
    assert both.est_err < 1e-9, both.est_err
    assert not both.flag_mismatch


def test_compiled_plant_step_equals_plant_py(pkg, build):
    """One Ts of RK4 at Ts/10: C kernel vs plant.step, random states up to 10 rad/s."""
    c, py = PlantStep(pkg, 0.005, build), PythonPlant(pkg, 0.005)
    rng = np.random.default_rng(3)
    for _ in range(300):
        state = np.concatenate([rng.uniform(-np.pi, np.pi, 3), rng.uniform(-10, 10, 3)])
        tau = rng.uniform(-2, 2, 3)
        for a, b in zip(c(state, tau), py(state, tau), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))


def test_payload_option_agrees_between_plant_paths_and_with_a_spec_without_payload(
        pkg, build):
    """Two derivations of a changed payload: the SX recursion with the last inertia moved
    (compiled step) and the point-mass terms J_p^T J_p ... (plant.py); and removing the
    whole payload must give the dynamics of the same arm specified without one."""
    from conftest import ROOT as root

    from generator.numeric.kernels import casadi_functions
    from generator.robot_model import build_model
    from generator.spec import parse_spec

    p = pkg.plant
    rng = np.random.default_rng(4)
    for dm in (0.25, -p.PAYLOAD_MASS):
        c = PlantStep(pkg, 0.005, build, payload_delta=dm)
        py = PythonPlant(pkg, 0.005, payload_delta=dm)
        for _ in range(50):
            state = np.concatenate([rng.uniform(-np.pi, np.pi, 3), rng.uniform(-5, 5, 3)])
            tau = rng.uniform(-1, 1, 3)
            for a, b in zip(c(state, tau), py(state, tau), strict=True):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
    text = (root / "robots" / "planar3.yaml").read_text()
    bare = "\n".join(ln for ln in text.splitlines() if not ln.startswith("payload"))
    assert bare != text
    k = casadi_functions(build_model(parse_spec(bare, "bare.yaml")))
    for _ in range(10):
        q, qd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-5, 5, 3)
        dm = -p.PAYLOAD_MASS
        np.testing.assert_allclose(p.mass_matrix(q) + dm * p.payload_mass_matrix(q),
                                   call(k["mass"], q)[0], atol=1e-14)
        np.testing.assert_allclose(p.coriolis(q, qd) + dm * p.payload_coriolis(q, qd),
                                   call(k["coriolis"], q, qd)[0], atol=1e-13)
        np.testing.assert_allclose(p.gravity(q) + dm * p.payload_gravity(q),
                                   call(k["gravity"], q)[0].ravel(), atol=1e-13)


def test_rv_adapts_to_a_heavier_payload(pkg, scenario, build):
    """The plant carries 0.20 kg instead of 0.10; the controller is not told. (At 0.25 kg
    the initial error saturates the 2 N m joints within 0.1 s and the run diverges.)"""
    sc = dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant,
                                                                 payload_delta=0.10))
    c = Controller(pkg, "double", build)
    c.init(scenario.configs["rv"])
    log = run(pkg, sc, c, PlantStep(pkg, sc.ts, build, payload_delta=0.10), sc.duration)
    e = np.linalg.norm(log.x[:, :2] - log.x_d[:, :2], axis=1)
    assert not log.diverged and e[-200:].max() < 1e-3


def test_plant_step_matches_a_fine_independent_integration(pkg, build):
    """The RK4 step against scipy's adaptive integrator on plant.forward_dynamics."""
    from scipy.integrate import solve_ivp

    step = PlantStep(pkg, 0.005, build)
    state = np.array([0.3, -1.0, 0.8, 1.0, -2.0, 0.5])
    tau = np.array([0.2, -0.1, 0.05])

    def f(_t, z):
        return np.concatenate([z[3:], pkg.plant.forward_dynamics(z[:3], z[3:], tau)])

    ref = solve_ivp(f, (0, 0.005), state, rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(step(state, tau)[0], ref, atol=1e-9)


def test_rv_and_rvs_converge_and_rv_tracks_better(pkg, scenario, build):
    errors = {}
    for kind in ("rv", "rvs"):
        c = Controller(pkg, "double", build)
        c.init(scenario.configs[kind])
        log = run(pkg, scenario, c, PlantStep(pkg, scenario.ts, build), scenario.duration)
        e = np.linalg.norm(log.x[:, :2] - log.x_d[:, :2], axis=1)
        assert not log.diverged
        assert e[-200:].max() < 1e-3, (kind, e[-200:].max())  # last second below 1 mm
        errors[kind] = e.mean()
    assert errors["rv"] < errors["rvs"]


@pytest.mark.parametrize("kind", ["rv", "rvs"])
def test_float_and_double_runs_agree_within_the_stated_bound(pkg, scenario, build, kind):
    """Stated bound: task position within 1 um and torque within 1e-4 N m over 10 s.

    float has eps = 1.2e-7; the loop is contracting (the errors converge), so rounding
    does not accumulate beyond a few hundred eps of the signals (0.1 m, 1 N m)."""
    logs = []
    for precision in ("double", "float"):
        c = Controller(pkg, precision, build)
        c.init(scenario.configs[kind])
        logs.append(run(pkg, scenario, c, PlantStep(pkg, scenario.ts, build), scenario.duration))
    d, f = logs
    assert np.abs(d.x[:, :2] - f.x[:, :2]).max() < 1e-6
    assert np.abs(d.tau - f.tau).max() < 1e-4


def _measure(pkg, q, q_dot, t=0.0, scenario=None):
    p = pkg.plant
    x_d, xd_d, xdd_d = scenario.trajectory(t)
    return (t, q, q_dot, p.fk(q), p.jacobian(q) @ q_dot, x_d, xd_d, xdd_d)


def test_nan_measurement_gives_safe_torque_and_latches(pkg, scenario, build):
    cfg = dataclasses.replace(scenario.configs["rv"], a_d0=pkg.plant.A_D.copy())
    c = Controller(pkg, "double", build)
    c.init(cfg)
    q, qd = scenario.q0, scenario.q_dot0
    tau, flags = c.step(*_measure(pkg, q, qd, scenario=scenario))
    assert flags & FAULT["INPUT"] == 0
    bad = list(_measure(pkg, q, qd, 0.005, scenario))
    bad[2] = np.array([np.nan, 0.0, 0.0])  # q_dot
    tau, flags = c.step(*bad)
    assert flags & FAULT["INPUT"] and flags & FAULT["SAFE_MODE"]
    assert np.all(np.isfinite(tau))
    # gravity compensation Y_d(q, 0, 0, 0) a_d_hat with the last good a_d_hat, which is one
    # Euler step from A_D, so also close to the plant's own G(q)
    z = np.zeros(3)
    np.testing.assert_allclose(tau, pkg.plant.regressor_d(q, z, z, z) @ c.read("a_d_hat"),
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(tau, pkg.plant.gravity(q), rtol=1e-2, atol=1e-12)
    # latched: good measurements afterwards still get the safe torque, until reset
    tau2, flags2 = c.step(*_measure(pkg, q, qd, 0.01, scenario))
    assert flags2 & FAULT["SAFE_MODE"] and c.read("latched") & FAULT["INPUT"]
    np.testing.assert_allclose(tau2, tau, rtol=1e-12)
    assert np.all(np.isfinite(c.read("a_d_hat")))
    c.reset()
    _, flags3 = c.step(*_measure(pkg, q, qd, 0.015, scenario))
    assert flags3 == 0 and c.read("latched") == 0


def test_nan_in_q_gives_zero_torque_in_zero_safe_mode(pkg, scenario, build):
    cfg = dataclasses.replace(scenario.configs["rvs"], safe_mode=0)
    c = Controller(pkg, "float", build)
    c.init(cfg)
    sig = list(_measure(pkg, scenario.q0, scenario.q_dot0, scenario=scenario))
    sig[1] = np.array([0.1, np.inf, 0.2])
    tau, flags = c.step(*sig)
    assert flags & FAULT["INPUT"] and np.all(tau == 0.0)


def test_singular_jacobian_is_damped_bounded_and_flagged(pkg, scenario, build):
    """Stretched arm (q2 = q3 = 0): det J = l1 l2 sin q2 = 0. No torque limit, so the
    bound comes from the damped inverse alone; C and the oracle agree on it."""
    cfg = dataclasses.replace(scenario.configs["rv"], tau_max=np.full(3, 1e9))
    c = Controller(pkg, "double", build)
    c.init(cfg)
    ref = ReferenceController(pkg.plant, cfg)
    q, qd = np.array([0.7, 0.0, 0.0]), np.array([0.1, 0.0, 0.0])
    sig = _measure(pkg, q, qd, scenario=scenario)
    tau, flags = c.step(*sig)
    tau_r, flags_r = ref.step(*sig)
    assert flags & FAULT["SINGULAR"] and flags == flags_r
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(c.read("q_ddot_r")))
    # the damped inverse has norm <= 1/(2 mu): q_dot_r = Jinv (x_dot_d - alpha dx) is bounded
    x_d, x_dot_d = sig[5], sig[6]
    e = x_dot_d - cfg.alpha * (sig[3] - x_d)
    assert np.linalg.norm(c.read("q_dot_r")) <= np.linalg.norm(e) / (2 * cfg.damping) * 1.0001
    np.testing.assert_allclose(tau, tau_r, rtol=1e-7, atol=1e-9)
    assert c.read("latched") & FAULT["SINGULAR"]
    # with the spec's torque limits the output stays inside them
    c.init(scenario.configs["rv"])
    tau, _ = c.step(*sig)
    assert np.all(np.abs(tau) <= scenario.configs["rv"].tau_max)


def test_a_k_driven_through_zero_is_flagged(pkg, scenario, build):
    cfg = dataclasses.replace(scenario.configs["rv"], a_k0=np.array([0.09, 0.0, 0.115]))
    c = Controller(pkg, "double", build)
    c.init(cfg)
    tau, flags = c.step(*_measure(pkg, scenario.q0, scenario.q_dot0, scenario=scenario))
    assert flags & FAULT["SINGULAR"] and np.all(np.isfinite(tau))


@pytest.mark.parametrize("kind", ["rv", "rvs"])
def test_full_adaptation_gains_take_the_full_product(pkg, scenario, build, kind):
    """The controller multiplies a diagonal Gamma_d or Gamma_k as a diagonal (every shipped
    tuning is one); full symmetric gains, with every entry non-zero, must still take the
    whole matrix product: C and the numpy oracle in lockstep over 1 s."""
    base = scenario.configs[kind]
    rng = np.random.default_rng(11)
    v = rng.uniform(0.5, 1.0, len(base.a_d0)) * np.sqrt(np.diag(base.Gamma_d))
    w = rng.uniform(0.5, 1.0, len(base.a_k0))
    Gd = base.Gamma_d + 0.3 * np.outer(v, v)
    Gk = base.Gamma_k + 30.0 * np.outer(w, w)
    assert np.all(Gd != 0) and np.all(Gk != 0)
    cfg = dataclasses.replace(base, Gamma_d=Gd, Gamma_k=Gk)
    c = Controller(pkg, "double", build)
    assert c.init(cfg) == 0
    both = Lockstep(c, ReferenceController(pkg.plant, cfg))
    log = run(pkg, scenario, both, PlantStep(pkg, scenario.ts, build), 1.0)
    assert log.steps == 200 and not log.diverged
    assert both.tau_err < 1e-9 and both.est_err < 1e-9, (both.tau_err, both.est_err)
    # and the run differs from the diagonal gains' (the off-diagonal terms did act)
    c.init(base)
    diag = run(pkg, scenario, c, PlantStep(pkg, scenario.ts, build), 1.0)
    assert np.abs(diag.a_d_hat - log.a_d_hat).max() > 1e-9


def test_saturation_holds_the_limits(pkg, scenario, build):
    cfg = dataclasses.replace(scenario.configs["rv"], tau_max=np.array([0.05, 0.04, 0.03]))
    c = Controller(pkg, "double", build)
    c.init(cfg)
    log = run(pkg, scenario, c, PlantStep(pkg, scenario.ts, build), 1.0)
    assert np.all(np.abs(log.tau) <= cfg.tau_max + 1e-15)
    assert np.any(log.flags & FAULT["SATURATED"])


def test_projection_keeps_estimates_in_their_box(pkg, scenario, build):
    A_D, A_K = pkg.plant.A_D, pkg.plant.A_K
    cfg = dataclasses.replace(scenario.configs["rv"], projection=1,
                              Gamma_d=scenario.configs["rv"].Gamma_d * 1e3,
                              a_d_min=0.7 * A_D, a_d_max=1.3 * A_D,
                              a_k_min=0.7 * A_K, a_k_max=1.3 * A_K)
    c = Controller(pkg, "double", build)
    c.init(cfg)
    log = run(pkg, scenario, c, PlantStep(pkg, scenario.ts, build), 2.0)
    assert np.all(log.a_d_hat >= cfg.a_d_min - 1e-15) and np.all(log.a_d_hat <= cfg.a_d_max)
    assert np.all(log.a_k_hat >= cfg.a_k_min - 1e-15) and np.all(log.a_k_hat <= cfg.a_k_max)
    assert np.any(log.flags & FAULT["PROJECTED"])


@pytest.mark.parametrize("field,value", [("ts", 0.0), ("alpha", -1.0), ("damping", 0.0),
                                         ("kind", 7), ("safe_mode", 3)])
def test_bad_config_is_rejected(pkg, scenario, build, field, value):
    cfg = dataclasses.replace(scenario.configs["rv"], **{field: value})
    assert Controller(pkg, "double", build).init(cfg) == 0x40  # FAULT_CONFIG


def test_nan_gain_is_rejected(pkg, scenario, build):
    K = scenario.configs["rv"].K.copy()
    K[1, 2] = np.nan
    cfg = dataclasses.replace(scenario.configs["rv"], K=K)
    assert Controller(pkg, "float", build).init(cfg) == 0x40


class Recorder:
    def __init__(self, c):
        self.c, self.q_dot_r, self.q_ddot_r = c, [], []

    def step(self, *signals):
        out = self.c.step(*signals)
        self.q_dot_r.append(self.c.read("q_dot_r").copy())
        self.q_ddot_r.append(self.c.read("q_ddot_r").copy())
        return out

    def snapshot(self):
        return self.c.snapshot()


def _derivative_mismatch(pkg, scenario, build, kind: str, ts: float) -> tuple[float, float]:
    sc = dataclasses.replace(scenario, ts=ts)
    cfg = dataclasses.replace(scenario.configs[kind], ts=ts)
    rec = Recorder(Controller(pkg, "double", build))
    rec.c.init(cfg)
    run(pkg, sc, rec, PlantStep(pkg, sc.ts, build), 0.3)
    qr, qrr = np.array(rec.q_dot_r), np.array(rec.q_ddot_r)
    fd = (qr[2:] - qr[:-2]) / (2 * ts)
    start = int(0.01 / ts)  # past the first 10 ms
    return float(np.abs(fd - qrr[1:-1])[start:].max()), float(np.abs(qrr).max())


@pytest.mark.parametrize("kind", ["rv", "rvs"])
def test_q_ddot_r_is_the_time_derivative_of_q_dot_r(pkg, scenario, build, kind):
    """docs/controllers.md: q_ddot_r is the exact derivative of q_dot_r, the a_k_hat_dot term of
    dJ_hat/dt included (that is what makes eq. 13 hold). Central differences of the logged
    q_dot_r against the logged q_ddot_r, early in the run while a_k_hat moves fast. The
    forward-Euler adaptation makes the mismatch O(Ts); a missing term would not shrink
    with Ts. So: halving Ts halves it."""
    e1, scale = _derivative_mismatch(pkg, scenario, build, kind, 0.0005)
    e2, _ = _derivative_mismatch(pkg, scenario, build, kind, 0.00025)
    assert e2 < 0.6 * e1, (e1, e2)
    assert e2 < 0.05 * scale, (e2, scale)


def test_controller_builds_for_every_shipped_robot(tmp_path):
    """controller.c (double and float) compiles warning-free for each shipped package."""
    for name in ("planar3", "puma560", "scara4"):
        base = ROOT / "generated" / name
        for stem in ("controller", "controller_float"):
            cmd = ["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wdouble-promotion",
                   "-Wconversion", "-Wfloat-conversion", "-Wsign-conversion", "-Werror",
                   "-c", str(base / f"{stem}.c"), "-o", str(tmp_path / f"{name}_{stem}.o")]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("kind", ["rv", "rvs"])
def test_redundant_arm_c_equals_oracle_and_tracks(build, kind):
    """SCARA (n = 4, position task m = 3): the right-inverse path J^T (J J^T)^-1 of the C
    against the oracle's, step by step, and the circle tracked to a millimetre."""
    pkg = load_package(ROOT / "generated" / "scara4")
    sc = load_scenario(ROOT / "scenarios" / "scara4-circle.yaml", pkg)
    c = Controller(pkg, "double", build)
    assert c.init(sc.configs[kind]) == 0
    both = Lockstep(c, ReferenceController(pkg.plant, sc.configs[kind]))
    log = run(pkg, sc, both, PlantStep(pkg, sc.ts, build), 3.0)
    assert both.tau_err < 1e-9 and both.est_err < 1e-9, (both.tau_err, both.est_err)
    assert not both.flag_mismatch
    e = np.linalg.norm(log.x - log.x_d, axis=1)
    assert not log.diverged and e[-500:].max() < 1e-3, e[-500:].max()


@pytest.mark.parametrize("kind", ["rv", "rvs"])
def test_a_joint_held_at_its_torque_limit_feeds_no_adaptation(pkg, scenario, build, kind):
    """Conditional integration (docs/controllers.md, "Saturation"): the s of a joint
    whose torque is clipped is left out of eq. 11. Every joint clipped in every period:
    the estimates never move, exactly. One joint clipped: the others' adaptation goes
    on, and the C equals the oracle."""
    cfg = dataclasses.replace(scenario.configs[kind], tau_max=np.full(pkg.n, 1e-6))
    c = Controller(pkg, "double", build)
    assert c.init(cfg) == 0
    log = run(pkg, scenario, c, PlantStep(pkg, scenario.ts, build), 0.3)
    assert np.all(log.flags & FAULT["SATURATED"])
    assert np.array_equal(log.a_d_hat, np.broadcast_to(cfg.a_d0, log.a_d_hat.shape))

    tau_max = np.array([1e3, 1e3, 0.004])
    cfg = dataclasses.replace(scenario.configs[kind], tau_max=tau_max)
    c = Controller(pkg, "double", build)
    assert c.init(cfg) == 0
    both = Lockstep(c, ReferenceController(pkg.plant, cfg))
    log = run(pkg, scenario, both, PlantStep(pkg, scenario.ts, build), 1.0)
    clipped = np.abs(log.tau[:, 2]) >= tau_max[2] * (1 - 1e-12)
    assert 0.1 < clipped.mean() < 1.0, clipped.mean()  # clipped some of the time
    assert both.tau_err < 1e-9 and both.est_err < 1e-9, (both.tau_err, both.est_err)
    assert not both.flag_mismatch
    assert np.abs(log.a_d_hat[-1] - cfg.a_d0).max() > 1e-6  # the rest still adapts
