"""URDF arms shipped inside a PyPI package (example-robot-data: the Franka Panda, 7-DOF,
and the UR5, 6-DOF) against Pinocchio (PyPI ``pin``), a rigid-body library that reads
the same URDF by itself: M, C(q, q_dot) q_dot, G and the Slotine-Li regressor Y_d a_d
(= RNEA(q, q_dot, q_ddot_r) + the URDF's friction, at q_dot_r = q_dot) agree on random
states to 1e-9 relative, and so do the tool position and the Jacobian (the reader takes the UR5's
rpy 1.57079632679 as pi/2, 5e-12 rad off: its FK agrees to 4e-12, not to rounding).

Off-chain joints (the Panda's fingers) are locked at zero on both sides: ours merges
their links into the hand (docs/spec.md, "URDF"), Pinocchio's buildReducedModel does
the same. Skips, saying why, where pin or example-robot-data cannot be installed.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import example_robot_urdf, pinocchio_chain

from generator.numeric.kernels import casadi_functions
from generator.robot_model import build_model
from generator.spec import parse_spec
from generator.spec.urdf import spec_text
from generator.verify.check import evaluate

pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) is not installed: make venv "
                                             "installs it where PyPI has a wheel for this "
                                             "machine")
ARMS = [("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp"),
        ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
        # its inertials turned into link frames leave products of inertia of 1e-16 beside
        # moments of 1e-3 (refused as too small a quantity until the reader wrote them 0)
        ("kinova_description/robots/kinova.urdf", "j2s6s200_link_base",
         "j2s6s200_end_effector")]


def _configuration(pm, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of joint angles q: a continuous joint (no limits, as
    the Kinova's) is the pair (cos q, sin q) there, one angle here."""
    out = []
    for joint, value in zip(list(pm.joints)[1:], q, strict=True):
        out += [np.cos(value), np.sin(value)] if joint.nq == 2 else [value]
    return np.array(out)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@pytest.mark.parametrize("rel,base,tip", ARMS, ids=["panda", "ur5", "kinova"])
def test_generated_dynamics_equal_pinocchio_on_a_pypi_urdf(rel, base, tip):
    path = example_robot_urdf(rel)
    spec = parse_spec(spec_text(path, base, tip))
    model = build_model(spec)
    # the URDF's <dynamics damping friction>: ours adapts them, Pinocchio's RNEA has none
    fv = np.array([lk.viscous for lk in spec.links])
    fc = np.array([lk.coulomb for lk in spec.links])
    k = casadi_functions(model)
    a_d = np.array(model.A_D, dtype=float)

    pm = pinocchio_chain(pin, path, base, tip, snapped=False)
    assert pm.nv == spec.n
    data = pm.createData()
    tip_frame = pm.getFrameId(tip)
    # the root: Pinocchio's world is the URDF root; ours is the base link
    pin.framesForwardKinematics(pm, data, pin.neutral(pm))
    base_pose = data.oMf[pm.getFrameId(base)]
    # (the Kinova's base link sits on the root turned a quarter about z: positions and
    # Jacobians are compared in the base's frame; gravity, along z, is the same in both)
    R0, t0 = base_pose.rotation, base_pose.translation
    assert np.allclose(R0[:, 2], [0, 0, 1])

    rng = np.random.default_rng(11)
    n = spec.n
    for _ in range(6):
        q, q_dot, q_ddot_r = (rng.uniform(-1.5, 1.5, n) for _ in range(3))
        q_pin = _configuration(pm, q)
        M_ref = pin.crba(pm, data, q_pin)
        M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
        G_ref = pin.computeGeneralizedGravity(pm, data, q_pin)
        Cqd_ref = pin.rnea(pm, data, q_pin, q_dot, np.zeros(n)) - G_ref
        tau_ref = pin.rnea(pm, data, q_pin, q_dot, q_ddot_r) + fv * q_dot + fc * np.sign(q_dot)
        assert _rel(evaluate(k["mass"], q)[0], M_ref) < 1e-9
        assert _rel(evaluate(k["gravity"], q)[0].ravel(), G_ref) < 1e-9
        assert _rel(evaluate(k["coriolis"], q, q_dot)[0] @ q_dot, Cqd_ref) < 1e-9
        Y = evaluate(k["regressor_d"], q, q_dot, q_dot, q_ddot_r)[0]
        assert _rel(Y @ a_d, tau_ref) < 1e-9

        pin.framesForwardKinematics(pm, data, q_pin)
        p_ref = R0.T @ (data.oMf[tip_frame].translation - t0)
        assert _rel(evaluate(k["fk_true"], q)[0].ravel(), p_ref) < 1e-9
        J_ref = pin.computeFrameJacobian(pm, data, q_pin, tip_frame,
                                         pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        J_ref = R0.T @ J_ref
        J = evaluate(k["jacobian"], q, np.array(model.A_K, dtype=float))[0]
        assert _rel(J, J_ref) < 1e-9
