"""Base parameters: planar3 against docs/controllers.md, and random planar arms."""

from __future__ import annotations

import numpy as np
import oracle
import pytest
from conftest import call, model_of, planar_spec_text, slotine_li_rhs
from hypothesis import given, settings
from hypothesis import strategies as st

from generator.numeric.kernels import casadi_functions
from generator.robot_model import build_model
from generator.spec import load_spec, parse_spec


def controllers_md_a_d() -> np.ndarray:
    """p1..p9 (the paper's a1..a9) typed from docs/controllers.md's formulas with the
    paper's numbers."""
    l1, l2, l3 = 0.09, 0.063, 0.115
    m1, m2, m3, mp = 0.15, 0.10, 0.28, 0.10
    lc1, lc2, lc3 = l1 / 2, l2 / 2, l3 / 2
    I1, I2, I3 = (m * l**2 / 12 for m, l in ((m1, l1), (m2, l2), (m3, l3)))
    # m3, I3, lc3 include the payload at the tip
    M3 = m3 + mp
    LC3 = (m3 * lc3 + mp * l3) / M3
    J3 = I3 + m3 * (lc3 - LC3) ** 2 + mp * (l3 - LC3) ** 2
    g = 9.81
    return np.array([
        I1 + m1 * lc1**2 + (m2 + M3) * l1**2, I2 + m2 * lc2**2 + M3 * l2**2, J3 + M3 * LC3**2,
        l1 * (m2 * lc2 + M3 * l2), M3 * l1 * LC3, M3 * l2 * LC3,
        g * (m1 * lc1 + (m2 + M3) * l1), g * (m2 * lc2 + M3 * l2), g * M3 * LC3])


def test_planar3_has_the_nine_base_parameters_of_controllers_md():
    m = model_of("planar3")
    assert m.base.names == tuple(f"p{i}" for i in range(1, 10))
    np.testing.assert_allclose(m.A_D, controllers_md_a_d(), rtol=1e-12)
    kinds = [p.kind for p in m.base.parameters]
    assert kinds == ["inertia"] * 6 + ["gravity"] * 3
    # no link length is left inside Y_d: the controller does not know them
    assert not m.Y_d.free_symbols & set(m.a_k)


def test_known_lengths_shrink_the_set_to_six(tmp_path):
    text = (tmp_path / "p.yaml")
    src = load_spec("robots/planar3.yaml").path
    body = open(src).read().replace("uncertain: [l1, l2, l3]", "uncertain: []")
    text.write_text(body)
    m = build_model(load_spec(text))
    assert len(m.A_D) == 6
    # lengths known -> they are numbers inside Y_d, and the grouping still holds
    k = casadi_functions(m)
    rng = np.random.default_rng(0)
    q, qd, v, w = rng.uniform(-2, 2, (4, 3))
    (Y,) = call(k["regressor_d"], q, qd, v, w)
    np.testing.assert_allclose(Y @ m.A_D, slotine_li_rhs(k, q, qd, v, w), atol=1e-12)


def test_base_parameter_formulas_read_as_physics():
    m = model_of("planar3")
    a4 = m.base.parameters[3]
    assert {s.name for s in a4.formula.free_symbols} == {"hx_2", "l1", "l2", "m_3"}


@settings(max_examples=6, deadline=None)
@given(joints=st.text("RP", min_size=2, max_size=4),
       lengths=st.lists(st.sampled_from([0.05, 0.1, 0.2, 0.35]), min_size=4, max_size=4),
       masses=st.lists(st.sampled_from([0.1, 0.5, 1.0, 2.0]), min_size=4, max_size=4),
       friction=st.sampled_from([0.0, 0.2]))
def test_random_planar_arms(joints, lengths, masses, friction):
    """Any n, revolute or prismatic: identities and the second derivation hold."""
    n = len(joints)
    spec = parse_spec(planar_spec_text(joints, lengths[:n], masses[:n], friction=friction))
    m = build_model(spec)
    k = casadi_functions(m)
    rng = np.random.default_rng(n)
    for _ in range(3):
        q, qd, v, w = rng.uniform(-2, 2, (4, n))
        (Y,) = call(k["regressor_d"], q, qd, v, w)
        M = call(k["mass"], q)[0]
        rhs = slotine_li_rhs(k, q, qd, v, w)
        np.testing.assert_allclose(Y @ m.A_D, rhs, atol=1e-10 * max(1, np.abs(rhs).max()))
        np.testing.assert_allclose(M, oracle.mass_matrix(spec, q), atol=1e-12)
        np.testing.assert_allclose(call(k["coriolis"], q, qd)[0], oracle.coriolis(spec, q, qd),
                                   atol=1e-7)
    W = np.vstack([call(k["regressor_d"], *rng.uniform(-2, 2, (4, n)))[0]
                   for _ in range(3 * len(m.A_D) + 3)])
    assert np.linalg.matrix_rank(W / np.linalg.norm(W, axis=0)) == len(m.A_D)


@pytest.mark.parametrize("name", ["puma560", "scara4"])
def test_uncertain_lengths_never_appear_in_Y_d(name):
    m = model_of(name)
    assert not m.Y_d.free_symbols & set(m.a_k)


MDH_ARM = """
name: mdh3
convention: mdh
gravity: [0.0, 0.0, -9.81]
links:
  - {joint: revolute, a: 0.0, alpha: 0, d: 0.1, mass: 1.0, com: [0.0, 0.0, 0.05],
     inertia: {xx: 0.01, yy: 0.01, zz: 0.005}}
  - {joint: revolute, a: 0.05, alpha: -90deg, d: 0.0, mass: 2.0, com: [0.15, 0.01, 0.0],
     inertia: {xx: 0.004, yy: 0.02, zz: 0.02, xy: 0.001}}
  - {joint: prismatic, a: 0.3, alpha: pi/2, d: 0.05, mass: 0.5, com: [0.0, 0.0, -0.1],
     inertia: {xx: 0.003, yy: 0.003, zz: 0.0005}, friction: {viscous: 0.1}}
tool: {offset: [0.0, 0.0, 0.04]}
task: [x, y, z]
kinematics: {uncertain: [a2, tool_z]}
"""


def test_modified_dh_arm_agrees_with_the_oracle():
    """Craig's convention, a prismatic joint and an uncertain length in the dynamics."""
    spec = parse_spec(MDH_ARM, "mdh3.yaml")
    m = build_model(spec)
    k = casadi_functions(m)
    assert not m.Y_d.free_symbols & set(m.a_k)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q, qd, v, w = rng.uniform(-2, 2, (4, 3))
        np.testing.assert_allclose(call(k["fk_true"], q)[0].ravel(), oracle.task(spec, q),
                                   atol=1e-12)
        M = call(k["mass"], q)[0]
        np.testing.assert_allclose(M, oracle.mass_matrix(spec, q), atol=1e-12)
        np.testing.assert_allclose(call(k["gravity"], q)[0].ravel(), oracle.gravity(spec, q),
                                   atol=1e-7)
        np.testing.assert_allclose(call(k["coriolis"], q, qd)[0],
                                   oracle.coriolis(spec, q, qd), atol=1e-7)
        (Y,) = call(k["regressor_d"], q, qd, v, w)
        rhs = slotine_li_rhs(k, q, qd, v, w)
        np.testing.assert_allclose(Y @ m.A_D, rhs, atol=1e-10 * max(1, np.abs(rhs).max()))


@pytest.mark.parametrize("joints,lengths,masses", [
    ("RRR", [100, 1e-6, 0.1], [1e5, 1e-9, 1.0]),
    ("RPR", [1e-3, 50, 0.2], [1e-6, 3.0, 1e4]),
])
def test_numbers_spanning_many_decades_still_derive(joints, lengths, masses):
    """Within the spec's ranges the derivation never reaches "generator bug": an arm whose
    numbers span 14 decades keeps its own inertias where regrouping cannot reach 1e-12
    (regrouping only saves operations), and M, C and Y_d a_d still agree with the
    independent Lagrange oracle."""
    spec = parse_spec(planar_spec_text(joints, lengths, masses, friction=10.0))
    m = build_model(spec)
    k = casadi_functions(m)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, qd, v, w = rng.uniform(-2, 2, (4, 3))
        rhs = slotine_li_rhs(k, q, qd, v, w)
        scale = max(1.0, np.abs(rhs).max())
        (Y,) = call(k["regressor_d"], q, qd, v, w)
        np.testing.assert_allclose(Y @ m.A_D, rhs, atol=1e-9 * scale)
        M = oracle.mass_matrix(spec, q)
        np.testing.assert_allclose(call(k["mass"], q)[0], M, atol=1e-9 * np.abs(M).max())
        (tau,) = call(k["inverse_dynamics"], q, qd, v, w)
        np.testing.assert_allclose(tau.ravel(), rhs, atol=1e-9 * scale)


TILTED = """name: tilted
convention: dh
gravity: [0.0, 0.0, -9.81]
links:
  - {name: l1, joint: revolute, a: 0.3, alpha: 0.2, d: 0.1, theta: 0.3, mass: 2.0,
     com: [-0.1, 0.0, 0.0], inertia: {xx: 0.01, yy: 0.02, zz: 0.02}}
  - {name: l2, joint: revolute, a: 0.25, mass: 1.5, com: [-0.1, 0.01, 0.0],
     inertia: {xx: 0.01, yy: 0.015, zz: 0.015}}
  - {name: l3, joint: revolute, a: 0.1, mass: 0.5, com: [-0.05, 0.0, 0.0],
     inertia: {xx: 0.001, yy: 0.002, zz: 0.002}}
task: [x, y, z]
kinematics: {uncertain: [a2, a3]}
"""


def test_irrational_grouping_coefficients_are_not_rounded_away():
    """A tilted first joint (alpha = 0.2 rad) makes grouping coefficients like
    sin(0.2)**2: rounded to the shortest decimal within 1e-10 they left Y_d a_d 1.2e-10
    (relative) away from the plant's recursion; kept at the fit's precision it is 1e-12."""
    m = build_model(parse_spec(TILTED))
    k = casadi_functions(m)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(20):
        q, qd, v, w = rng.uniform(-2, 2, (4, 3))
        (Y,) = call(k["regressor_d"], q, qd, v, w)
        (tau,) = call(k["inverse_dynamics"], q, qd, v, w)
        worst = max(worst, np.abs(Y @ m.A_D - tau.ravel()).max() / max(1, np.abs(tau).max()))
    assert worst < 5e-12, worst


def test_the_proof_catches_a_wrong_grouping():
    """_prove (numeric: Y_d a_d against Y_full pi at random pi and L) accepts the real
    grouping and refuses one coefficient 1e-6 off, and a column dropped."""
    from dataclasses import replace

    import sympy as sp

    from generator.numeric import base_parameters as bp
    from generator.symbolic.engine import ToEngine

    m = model_of("planar3")
    spec, kin, dyn = m.spec, m.kin, m.dyn
    lengths = bp._uncertain_lengths(dyn, ToEngine().matrix(dyn.Y_full))
    states = np.random.default_rng(0).uniform(-np.pi, np.pi, size=(4, spec.n, 40))
    cands, _, yfull = bp._candidates(spec, kin, dyn, states, lengths)
    rng = np.random.default_rng(1)
    bp._prove(spec, kin, dyn, m.base, cands, rng, lengths[1], yfull)  # the real one
    params = list(m.base.parameters)
    params[3] = replace(params[3], formula=params[3].formula * sp.Rational(1000001, 1000000))
    with pytest.raises(AssertionError, match="generator bug"):
        bp._prove(spec, kin, dyn, replace(m.base, parameters=tuple(params)), cands, rng,
                  lengths[1], yfull)
    short = replace(m.base, Y_d=m.base.Y_d[:, :-1], parameters=m.base.parameters[:-1])
    with pytest.raises(AssertionError, match="generator bug"):
        bp._prove(spec, kin, dyn, short, cands, rng, lengths[1], yfull)


def test_tilted_gravity_regroups_and_agrees_with_the_oracle():
    """Gravity off the axes makes |g| = sqrt(9498)/10 a factor of the gravity-kind base
    parameters, so the regrouping's system is irrational (it is solved in exact
    rationals otherwise): the arm still derives, its plant keeps M and G of the
    independent Lagrange oracle, and Y_d a_d equals the plant's inverse dynamics."""
    spec = parse_spec(MDH_ARM.replace("gravity: [0.0, 0.0, -9.81]",
                                      "gravity: [0.8, -0.5, -9.7]"), "tilted_g.yaml")
    m = build_model(spec)
    k = casadi_functions(m)
    rng = np.random.default_rng(4)
    for _ in range(3):
        q, qd, v, w = rng.uniform(-2, 2, (4, 3))
        np.testing.assert_allclose(call(k["mass"], q)[0], oracle.mass_matrix(spec, q),
                                   atol=1e-12)
        np.testing.assert_allclose(call(k["gravity"], q)[0].ravel(), oracle.gravity(spec, q),
                                   atol=1e-7)
        (Y,) = call(k["regressor_d"], q, qd, v, w)
        (tau,) = call(k["inverse_dynamics"], q, qd, v, w)
        np.testing.assert_allclose(Y @ m.A_D, tau.ravel(),
                                   atol=1e-10 * max(1, np.abs(tau).max()))
