"""The model API's closed-loop parts: the controller object stepped against the model's
plant equals ``hil-run sil``'s run step for step, bit for bit; and the package's CasADi
functions of q compose into a user's own optimal-control problem (IPOPT, bundled with
CasADi), whose torques the compiled plant then follows."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

from contract.integration import BY_ORDER
from hil_runner.api import simulate
from hil_runner.bind.substeps import plant_integration
from hil_runner.model import load_model
from hil_runner.scenario import load_scenario, resolve_scenario

PLANAR3 = ROOT / "generated" / "planar3"


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


@pytest.mark.parametrize("kind,precision", [("rv", "double"), ("rvs", "double"),
                                            ("rv", "float")])
def test_the_controller_object_equals_a_sil_run_bit_for_bit(build, kind, precision):
    duration = 1.5
    sil = simulate(PLANAR3, "paper", kind, precision=precision, duration=duration,
                   build_dir=build)
    log = sil.arrays
    m = load_model(PLANAR3, build)
    sc = load_scenario(resolve_scenario("paper"), m.package)
    c = m.controller(kind, "paper", precision=precision)
    plant = m.plant(sc.ts, sc.plant.payload_delta)
    state = np.concatenate([sc.q0, sc.q_dot0])
    _, x, x_dot = plant.sense(state)
    n = m.n
    steps = int(round(duration / sc.ts))
    assert len(log["t"]) == steps
    limits = sc.plant.torque_limits
    for k in range(steps):
        t = k * sc.ts
        x_d, x_dot_d, x_ddot_d = sc.trajectory(t)
        tau = c.step(t, state[:n], state[n:], x, x_dot, x_d, x_dot_d, x_ddot_d)
        if limits is not None:
            tau = np.clip(tau, -limits, limits)
        assert np.array_equal(state[:n], log["q"][k]) and np.array_equal(x, log["x"][k])
        assert np.array_equal(tau, log["tau"][k]), k
        assert c.flags == log["flags"][k]
        state, x, x_dot = plant(state, tau)
    est = c.estimates
    assert np.array_equal(est["a_d"], log["a_d_hat"][-1])
    assert np.array_equal(est["a_k"], log["a_k_hat"][-1])
    # and the estimates moved: the adaptation ran
    assert not np.array_equal(est["a_d"], log["a_d_hat"][0])


def test_casadi_functions_of_q_make_an_optimal_control_problem(build):
    """Minimum effort from rest at q_a to rest at q_b in 0.4 s, on planar3's forward
    dynamics from functions.casadi (direct multiple shooting over 16 intervals, each
    integrated with the plant's own method: the same tableau and steps as
    ``plant_integration``), within the torque limits; the compiled plant, fed the
    optimal torques open loop, ends at q_b at rest, to 1e-8."""
    import casadi as ca

    m = load_model(PLANAR3, build)
    fd = m.casadi("forward_dynamics")
    assert fd.name_in() == ["q", "q_dot", "tau", "payload_delta"]
    n, N, T = m.n, 16, 0.4
    h = T / N
    q_a, q_b = np.array([0.3, -0.4, 0.6]), np.array([0.9, 0.2, -0.2])
    limit = np.array([j["torque_limit"] for j in m.package.manifest["joints"]])
    order, substeps = plant_integration(m.package, h)
    method = BY_ORDER[order]
    A = [[float(a) for a in row] for row in method.A]
    b = [float(w) for w in method.b]
    hs = h / substeps

    def f(z, tau):
        return ca.vertcat(z[n:], fd(z[:n], z[n:], tau, 0.0))

    def interval(z, tau):
        for _ in range(substeps):
            k = []
            for row in A:  # stage i: row i of the tableau, i entries
                stage = sum((a * kj for a, kj in zip(row, k, strict=True) if a), 0)
                k.append(f(z + hs * stage, tau))
            z = z + hs * sum(w * kj for w, kj in zip(b, k, strict=True) if w)
        return z

    opti = ca.Opti()
    Z, U = opti.variable(2 * n, N + 1), opti.variable(n, N)
    opti.minimize(ca.sumsqr(U) * h)
    opti.subject_to(Z[:, 0] == np.concatenate([q_a, np.zeros(n)]))
    opti.subject_to(Z[:, N] == np.concatenate([q_b, np.zeros(n)]))
    for k in range(N):
        opti.subject_to(Z[:, k + 1] == interval(Z[:, k], U[:, k]))
        opti.subject_to(opti.bounded(-limit, U[:, k], limit))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes",
                                                  "tol": 1e-10})
    sol = opti.solve()
    assert sol.stats()["success"]
    U_opt = np.array(sol.value(U)).reshape(n, N)
    plant = m.plant(h)
    state = np.concatenate([q_a, np.zeros(n)])
    for k in range(N):
        state, _, _ = plant(state, U_opt[:, k])
    assert np.max(np.abs(state[:n] - q_b)) < 1e-8 and np.max(np.abs(state[n:])) < 1e-8
    # (and the torques did it: gravity compensation alone keeps the arm at q_a)
    held = np.concatenate([q_a, np.zeros(n)])
    for _ in range(N):
        held, _, _ = plant(held, m.gravity(held[:n]))
    assert np.max(np.abs(held[:n] - q_a)) < 1e-6
    # a gradient of the function of q is CasADi's own: M's derivative by finite differences
    q = ca.SX.sym("q", n)
    dM = ca.Function("dM", [q], [ca.jacobian(m.casadi("mass")(q), q)])
    q0, e = np.array([0.2, 0.1, -0.4]), 1e-6
    for i in range(n):
        step = np.eye(n)[i] * e
        num = (m.mass(q0 + step) - m.mass(q0 - step)).ravel(order="F") / (2 * e)
        assert np.max(np.abs(np.array(dM(q0))[:, i] - num)) < 1e-8
