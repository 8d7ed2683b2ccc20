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

from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from generator.model import build_model
from generator.numeric.kernels import casadi_functions
from generator.spec import parse_spec
from generator.spec.urdf import spec_text
from generator.symbolic.kinematics import derive_kinematics
from generator.verify.check import evaluate

# Universal Robots' UR5 DH parameters (d1, a2, a3, d4, d5, d6; alpha1 = alpha4 = pi/2,
# alpha5 = -pi/2)
DH = [(0.0, "pi/2", 0.089159), (-0.425, "0", 0.0), (-0.39225, "0", 0.0),
      (0.0, "pi/2", 0.10915), (0.0, "-pi/2", 0.09465), (0.0, "0", 0.0823)]
RZ_PI = np.diag([-1.0, -1.0, 1.0])


def _urdf() -> Path:
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data (URDFs on PyPI) is not installed")
    return Path(str(dist.locate_file(
        "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf")))


def _dh_text(bodies: list[tuple[float, np.ndarray, np.ndarray]]) -> str:
    lines = ["name: ur5dh", "convention: dh", "links:"]
    for i, ((a, alpha, d), (m, c, I)) in enumerate(zip(DH, bodies, strict=True), start=1):
        I = [[float(x) for x in row] for row in I]  # noqa: N806
        lines.append(
            f"  - {{name: l{i}, joint: revolute, a: {a}, alpha: {alpha}, d: {d}, "
            f"mass: {float(m)!r}, "
            f"com: [{', '.join(repr(float(x)) for x in c)}], inertia: {{xx: {I[0][0]!r}, "
            f"yy: {I[1][1]!r}, zz: {I[2][2]!r}, xy: {I[0][1]!r}, xz: {I[0][2]!r}, "
            f"yz: {I[1][2]!r}}}}}")
    return "\n".join(lines) + "\ntask: [x, y, z]\n"


def _poses(kin) -> list[np.ndarray]:
    zero = {q: 0 for q in kin.q}
    return [np.array(p.subs(zero).evalf(), dtype=float) for p in kin.link_poses]


def test_the_ur5_urdf_and_its_dh_table_are_one_arm():
    urdf_model = build_model(parse_spec(spec_text(_urdf(), "base_link", "tool0")))
    # first the DH kinematics with point masses, to find each link's frame offset
    points = [(1.0, np.zeros(3), np.zeros((3, 3)))] * 6
    dh_frames = _poses(derive_kinematics(parse_spec(_dh_text(points))))
    base = np.eye(4)
    base[:3, :3] = RZ_PI
    bodies = []
    for lk, Tu, Td in zip(urdf_model.spec.links, _poses(urdf_model.kin), dh_frames,
                          strict=True):
        X = np.linalg.inv(base @ Td) @ Tu  # URDF link frame in the DH link frame
        R, p = X[:3, :3], X[:3, 3]
        bodies.append((lk.mass, R @ np.array(lk.com) + p, R @ np.array(lk.inertia) @ R.T))
    dh_model = build_model(parse_spec(_dh_text(bodies)))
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
