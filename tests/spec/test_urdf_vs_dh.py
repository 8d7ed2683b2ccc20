"""One UR5, two conventions: the URDF shipped in example-robot-data (read by codegen) and
Universal Robots' published standard-DH table give the same arm up to the frames.

- Kinematics: the URDF's base is the DH base turned by pi about z, with the same joint
  angles: fk_urdf(q) = Rz(pi) fk_dh(q) and J_urdf = Rz(pi) J_dh, to rounding.
- Dynamics: with the URDF's inertials moved into the DH link frames (each link's
  frames differ by a constant transform, found at q = 0 from the two models' own link
  poses), the DH model's torques Y_d a_d = M q_ddot_r + C q_dot_r + G + F equal the
  URDF model's on random states: different frames and base parameters, one arm.
"""

from __future__ import annotations

import numpy as np
from conftest import RZ_PI, ur5_dh_bodies, ur5_dh_text, ur5_urdf

from generator.numeric.kernels import casadi_functions
from generator.robot_model import build_model
from generator.spec import parse_spec
from generator.spec.urdf import spec_text
from generator.verify.check import evaluate


def test_the_ur5_urdf_and_its_dh_table_are_one_arm():
    urdf_model = build_model(parse_spec(spec_text(ur5_urdf(), "base_link", "tool0")))
    dh_model = build_model(parse_spec(ur5_dh_text(ur5_dh_bodies())))
    ku, kd = casadi_functions(urdf_model), casadi_functions(dh_model)
    a_u, a_d = (np.array(m.A_D, dtype=float) for m in (urdf_model, dh_model))
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, q_dot, v, w = (rng.uniform(-2, 2, 6) for _ in range(4))
        np.testing.assert_allclose(evaluate(ku["fk_true"], q)[0].ravel(),
                                   RZ_PI @ evaluate(kd["fk_true"], q)[0].ravel(), atol=1e-14)
        np.testing.assert_allclose(evaluate(ku["jacobian"], q, np.zeros(0))[0],
                                   RZ_PI @ evaluate(kd["jacobian"], q, np.zeros(0))[0],
                                   atol=1e-14)
        tau_u = evaluate(ku["regressor_d"], q, q_dot, v, w)[0] @ a_u
        tau_d = evaluate(kd["regressor_d"], q, q_dot, v, w)[0] @ a_d
        np.testing.assert_allclose(tau_u, tau_d, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(evaluate(ku["mass"], q)[0], evaluate(kd["mass"], q)[0],
                                   rtol=1e-9, atol=1e-10)


def test_the_two_ur5s_agree_in_pose_up_to_constant_frames():
    """With task [x, y, z, rx, ry, rz]: R_urdf(q) = Rz(pi) R_dh(q) C for one constant C
    (the tool frames differ: URDF tool0 against DH frame 6), and the angular rows of J,
    world angular velocities, turn with the base alone: J_w,urdf = Rz(pi) J_w,dh."""
    import sympy as sp
    from scipy.spatial.transform import Rotation

    from generator.symbolic.kinematics import derive_kinematics

    pose = ["x", "y", "z", "rx", "ry", "rz"]
    kins = [derive_kinematics(parse_spec(text)) for text in (
        spec_text(ur5_urdf(), "base_link", "tool0", task=pose),
        ur5_dh_text([(1.0, np.zeros(3), np.eye(3) * 0.01)] * 6, task=f"[{', '.join(pose)}]"))]
    fns = [sp.lambdify([list(k.q)], [k.x, k.J], modules="numpy") for k in kins]
    rng = np.random.default_rng(8)
    consts = []
    for _ in range(6):
        q = rng.uniform(-3, 3, 6)
        (xu, Ju), (xd, Jd) = ((np.array(x, float).ravel(), np.array(J, float))
                              for x, J in (f(q) for f in fns))
        np.testing.assert_allclose(xu[:3], RZ_PI @ xd[:3], atol=1e-14)
        Ru, Rd = (Rotation.from_rotvec(x[3:]).as_matrix() for x in (xu, xd))
        consts.append((RZ_PI @ Rd).T @ Ru)
        np.testing.assert_allclose(Ju[3:], RZ_PI @ Jd[3:], atol=1e-14)
    for C in consts[1:]:
        np.testing.assert_allclose(C, consts[0], atol=1e-12)
