"""Structural identities of the derived model, on random states (hypothesis).

Each check compares against an independent truth: a matrix identity, a finite
difference, an energy balance, or the separate Lagrange derivation in ``oracle``.
"""

from __future__ import annotations

import numpy as np
import oracle
import pytest
from conftest import call, kernels_of, model_of, slotine_li_rhs
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def vec(data, n, lo=-np.pi, hi=np.pi):
    return np.array(data.draw(st.lists(st.floats(lo, hi, allow_nan=False), min_size=n,
                                       max_size=n)))


def close(a, b, rtol=1e-10):
    scale = max(1.0, float(np.max(np.abs(b))) if np.size(b) else 1.0)
    np.testing.assert_allclose(a, b, rtol=0, atol=rtol * scale)


@SETTINGS
@given(data=st.data())
def test_mass_matrix_symmetric_positive_definite(robot, data):
    n = model_of(robot).spec.n
    (M,) = call(kernels_of(robot)["mass"], vec(data, n))
    close(M, M.T, 1e-13)
    assert np.linalg.eigvalsh(M).min() > 0


@SETTINGS
@given(data=st.data())
def test_M_dot_minus_2C_is_skew(robot, data):
    k = kernels_of(robot)
    n = model_of(robot).spec.n
    q, q_dot = vec(data, n), vec(data, n, -20, 20)
    h = 1e-6
    M_dot = (call(k["mass"], q + h * q_dot)[0] - call(k["mass"], q - h * q_dot)[0]) / (2 * h)
    (C,) = call(k["coriolis"], q, q_dot)
    N = M_dot - 2 * C
    scale = max(1.0, float(np.abs(M_dot).max()), float(np.abs(C).max()))
    np.testing.assert_allclose(N + N.T, 0, atol=1e-6 * scale)


@SETTINGS
@given(data=st.data())
def test_slotine_li_regressor(robot, data):
    """Y_d(q, q_dot, v, w) a_d = M w + C v + G + F, also for v != q_dot."""
    m, k = model_of(robot), kernels_of(robot)
    n = m.spec.n
    q, q_dot = vec(data, n), vec(data, n, -20, 20)
    v, w = vec(data, n, -20, 20), vec(data, n, -50, 50)
    (Y,) = call(k["regressor_d"], q, q_dot, v, w)
    rhs = slotine_li_rhs(k, q, q_dot, v, w)
    close(Y @ m.A_D, rhs)
    (tau,) = call(k["inverse_dynamics"], q, q_dot, v, w)
    close(tau.ravel(), rhs)
    (tau2,) = call(k["regressor_d_a"], q, q_dot, v, w, m.A_D)
    close(tau2.ravel(), rhs)
    (H,) = call(k["regressor_id"], q, q_dot, w)
    (Yq,) = call(k["regressor_d"], q, q_dot, q_dot, w)
    close(H, Yq)


@SETTINGS
@given(data=st.data())
def test_kinematic_regressor(robot, data):
    """Y_k(q, v) a_k + y_0 = J(q; a_k) v, and (J(a_hat) - J(a)) v = Y_k (a_hat - a)."""
    m, k = model_of(robot), kernels_of(robot)
    n, p = m.spec.n, len(m.A_K)
    q, v = vec(data, n), vec(data, n, -10, 10)
    a_hat = m.A_K * vec(data, p, 0.5, 1.5)
    Y_k, y_0 = call(k["regressor_k"], q, v)
    J = call(k["jacobian"], q, m.A_K)[0]
    J_hat = call(k["jacobian"], q, a_hat)[0]
    close(Y_k @ m.A_K + y_0.ravel(), J @ v)
    close((J_hat - J) @ v, Y_k @ (a_hat - m.A_K))


@SETTINGS
@given(data=st.data())
def test_jacobian_and_its_derivative_by_finite_differences(robot, data):
    m, k = model_of(robot), kernels_of(robot)
    n = m.spec.n
    q, q_dot = vec(data, n), vec(data, n, -5, 5)
    h = 1e-6
    fk = lambda qq: call(k["fk"], qq, m.A_K)[0].ravel()  # noqa: E731
    J = call(k["jacobian"], q, m.A_K)[0]
    close(J @ q_dot, (fk(q + h * q_dot) - fk(q - h * q_dot)) / (2 * h), 1e-7)
    Jf = lambda qq: call(k["jacobian"], qq, m.A_K)[0]  # noqa: E731
    J_dot = call(k["jacobian_dot"], q, q_dot, m.A_K)[0]
    close(J_dot, (Jf(q + h * q_dot) - Jf(q - h * q_dot)) / (2 * h), 1e-7)
    v = vec(data, n, -5, 5)
    (Jdv,) = call(k["jacobian_dot_v"], q, q_dot, m.A_K, v)
    close(Jdv.ravel(), J_dot @ v)


def test_regressor_has_full_column_rank(robot):
    m, k = model_of(robot), kernels_of(robot)
    n, p = m.spec.n, len(m.A_D)
    rng = np.random.default_rng(1)
    rows = [call(k["regressor_d"], *rng.uniform(-3, 3, (4, n)))[0] for _ in range(3 * p)]
    W = np.vstack(rows)
    assert np.linalg.matrix_rank(W / np.linalg.norm(W, axis=0)) == p


@pytest.mark.parametrize("name", ["planar3", "puma560"])
def test_unforced_frictionless_plant_conserves_energy(name):
    """RK4 at 0.1 ms for 0.5 s from a moving start: T + P drifts < 1e-7 relative."""
    m, k = model_of(name), kernels_of(name)
    n = m.spec.n
    rng = np.random.default_rng(7)
    q, q_dot = rng.uniform(-1, 1, n), rng.uniform(-2, 2, n)

    def f(q, q_dot):
        M = call(k["mass"], q)[0]
        rhs = call(k["coriolis"], q, q_dot)[0] @ q_dot + call(k["gravity"], q)[0].ravel()
        return q_dot, np.linalg.solve(M, -rhs)

    def energy(q, q_dot):
        T, P = call(k["energy"], q, q_dot)
        return float(T[0, 0] + P[0, 0])

    E0 = energy(q, q_dot)
    dt = 1e-4
    for _ in range(5000):
        k1 = f(q, q_dot)
        k2 = f(q + dt / 2 * k1[0], q_dot + dt / 2 * k1[1])
        k3 = f(q + dt / 2 * k2[0], q_dot + dt / 2 * k2[1])
        k4 = f(q + dt * k3[0], q_dot + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        q_dot = q_dot + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    T, _ = call(k["energy"], q, q_dot)
    assert T[0, 0] > 1e-3 * abs(E0)  # it really moved
    assert abs(energy(q, q_dot) - E0) < 1e-7 * max(abs(E0), float(T[0, 0]))


def test_energy_kernel_is_consistent_with_M_and_G(robot):
    """T = 1/2 q_dot^T M q_dot (M of the Lagrange oracle) and G = dP/dq (central
    differences)."""
    m, k = model_of(robot), kernels_of(robot)
    rng = np.random.default_rng(3)
    q, q_dot = rng.uniform(-2, 2, (2, m.spec.n))
    T, _ = call(k["energy"], q, q_dot)
    close(T[0, 0], 0.5 * q_dot @ oracle.mass_matrix(m.spec, q) @ q_dot, 1e-12)
    P = lambda qq: call(k["energy"], qq, q_dot)[1][0]  # noqa: E731
    close(call(k["gravity"], q)[0].ravel(), oracle.fd_jacobian(P, q)[0], 1e-7)


@pytest.mark.parametrize("seed", range(4))
def test_second_derivation_agrees(robot, seed):
    """Newton-Euler (generator) == Lagrange with Christoffel symbols (oracle)."""
    m, k = model_of(robot), kernels_of(robot)
    rng = np.random.default_rng(100 + seed)
    q, q_dot = rng.uniform(-np.pi, np.pi, m.spec.n), rng.uniform(-3, 3, m.spec.n)
    close(call(k["fk_true"], q)[0].ravel(), oracle.task(m.spec, q), 1e-12)
    close(call(k["mass"], q)[0], oracle.mass_matrix(m.spec, q), 1e-12)
    close(call(k["gravity"], q)[0].ravel(), oracle.gravity(m.spec, q), 1e-7)
    close(call(k["coriolis"], q, q_dot)[0], oracle.coriolis(m.spec, q, q_dot), 1e-8)
