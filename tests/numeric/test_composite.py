"""The composite-rigid-body M and C (generator/numeric/composite.py) against independent
truths: the 6 x 6 congruence X^T I X for the parallel-axis rule, the Newton-Euler
recursion's d tau/d w and d tau/d v for M and C (a second derivation), and
M_dot = C + C^T with M_dot by central differences of M along q_dot."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from conftest import SHIPPED, model_of
from hypothesis import given, settings
from hypothesis import strategies as st

from generator.numeric.composite import RigidInertia, coriolis_composite, mass_matrix_crba
from generator.numeric.recursion import recursion_sx
from generator.symbolic.newton_euler import plucker, spatial_inertia

finite = st.floats(-2.0, 2.0, allow_nan=False)


def _random_inertia(rng: np.random.Generator) -> np.ndarray:
    """A physical spatial inertia about the origin (COM c, tensor about the COM)."""
    m, c = rng.uniform(0.1, 3.0), rng.uniform(-0.5, 0.5, 3)
    A = rng.normal(size=(3, 3))
    I_c = A @ A.T + 0.1 * np.eye(3)
    I_o = I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    pi = [m, *(m * c), I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2]]
    return np.array(spatial_inertia([sp.Float(x) for x in pi]), dtype=float)


def _numbers(I: RigidInertia) -> np.ndarray:
    """The 6 x 6 matrix of a RigidInertia with constant entries."""
    m, h, Ib = (np.array(ca.DM(x), dtype=float) for x in (I.m, I.h, I.Ibar))
    H = np.array([[0, -h[2, 0], h[1, 0]], [h[2, 0], 0, -h[0, 0]], [-h[1, 0], h[0, 0], 0]])
    return np.block([[Ib, H], [H.T, m[0, 0] * np.eye(3)]])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), finite, finite, finite, finite, st.booleans())
def test_parallel_axis_rule_equals_the_congruence(seed, angle, px, py, pz, about_z):
    """in_parent(R, p) == X^T I X with X = plucker([R p; 0 1]), for a rotation about z
    (double-angle path) and for a general rotation (matrix path)."""
    rng = np.random.default_rng(seed)
    I6 = _random_inertia(rng)
    if about_z:
        R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                      [0, 0, 1]])
    else:
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    p = np.array([px, py, pz]) * (0.0 if about_z else 1.0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    X = np.array(plucker(sp.Matrix(T)), dtype=float)
    got = _numbers(RigidInertia.of(I6).in_parent(ca.SX(ca.DM(R)), ca.SX(ca.DM(p)), about_z))
    np.testing.assert_allclose(got, X.T @ I6 @ X, rtol=1e-12, atol=1e-12)


def test_rigid_inertia_rejects_a_matrix_off_the_pattern():
    I6 = _random_inertia(np.random.default_rng(0))
    I6[3, 4] = 0.1  # the mass block must be m 1
    with pytest.raises(ValueError, match="not a spatial inertia"):
        RigidInertia.of(I6)


def _functions(name: str):
    plant, q_sym, n = model_of(name).dyn.plant, model_of(name).q, model_of(name).spec.n
    q, qd, v, w = (ca.SX.sym(s, n) for s in ("q", "qd", "v", "w"))
    zero, no_g = ca.SX.zeros(n, 1), np.zeros(3)
    tau_M = recursion_sx(plant.frames, plant.inertias, no_g, q, zero, None, w, q_sym)
    tau_C = recursion_sx(plant.frames, plant.inertias, no_g, q, qd, v, zero, q_sym)
    return (ca.Function("M", [q], [mass_matrix_crba(plant.frames, plant.inertias, q, q_sym)]),
            ca.Function("C", [q, qd], [coriolis_composite(plant.frames, plant.inertias, q, qd,
                                                          q_sym)]),
            ca.Function("M_ne", [q], [ca.jacobian(tau_M, w)]),
            ca.Function("C_ne", [q, qd], [ca.jacobian(tau_C, v)]), n)


@pytest.mark.parametrize("name", SHIPPED)
def test_composite_M_and_C_equal_the_newton_euler_derivatives(name):
    M, C, M_ne, C_ne, n = _functions(name)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-5, 5, n)
        Mq, Cq = np.array(M(q)), np.array(C(q, qd))
        np.testing.assert_allclose(Mq, np.array(M_ne(q)), rtol=1e-12,
                                   atol=1e-13 * np.abs(Mq).max())
        np.testing.assert_allclose(Cq, np.array(C_ne(q, qd)), rtol=1e-12,
                                   atol=1e-13 * max(1.0, np.abs(Cq).max()))


@pytest.mark.parametrize("name", SHIPPED)
def test_M_dot_equals_C_plus_C_transpose(name):
    """The skew-symmetry of M_dot - 2C (docs/controllers.md's property of the Christoffel
    C), with M_dot = dM/dq q_dot by a central difference (error O(h^2))."""
    M, C, _, _, n = _functions(name)
    rng = np.random.default_rng(4)
    h = 1e-5
    for _ in range(10):
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n)
        M_dot = (np.array(M(q + h * qd)) - np.array(M(q - h * qd))) / (2 * h)
        Cq = np.array(C(q, qd))
        np.testing.assert_allclose(Cq + Cq.T, M_dot, atol=1e-7 * max(1.0, np.abs(M_dot).max()))
