"""The pose task's rotations (generator.numeric.rotation) against independent truths:
SciPy's Rotation (a separate implementation of exp and log), finite differences of the
error along moving frames, and the identity the controllers' Lyapunov argument rests on.

Edge cases are the ones a tool pointing down sits at: theta = pi exactly (the skew part
of R vanishes), about coordinate axes (ties in the symmetric part's diagonal), and
theta near 0 (every formula's series branch)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from generator.numeric import rotation

r_sym, R_sym = ca.SX.sym("r", 3), ca.SX.sym("R", 3, 3)
EXP = ca.Function("exp", [r_sym], [rotation.rotation_matrix(r_sym)])
LOG = ca.Function("log", [R_sym], [rotation.rotation_vector(R_sym)])
JLINV = ca.Function("jlinv", [r_sym], [rotation.left_jacobian_inverse(r_sym)])
_x = [ca.SX.sym(n, 6) for n in ("x", "x_dot", "x_d", "x_dot_d")]
ERR = ca.Function("err", _x, list(rotation.task_error(*_x)))

ANGLES = [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2, 0.5, np.pi / 2 - 1e-9, np.pi / 2,
          np.pi / 2 + 1e-9, 2.0, 3.0, np.pi - 1e-3, np.pi - 1e-7, np.pi - 1e-12, np.pi]


def _axes(rng) -> list[np.ndarray]:
    axes = [np.eye(3)[i] * s for i in range(3) for s in (1, -1)]
    axes += [np.array([1.0, 1.0, 0.0]) / np.sqrt(2), np.ones(3) / np.sqrt(3)]
    return axes + [a / np.linalg.norm(a) for a in rng.normal(size=(6, 3))]


def _same_rotation_vector(r: np.ndarray, ref: np.ndarray) -> float:
    """|r - ref|, where at theta = pi either of +-ref is the rotation vector."""
    err = np.linalg.norm(r - ref)
    if abs(np.linalg.norm(ref) - np.pi) < 1e-6:
        err = min(err, np.linalg.norm(r + ref))
    return float(err)


@pytest.mark.parametrize("theta", ANGLES)
def test_log_and_exp_agree_with_scipy(theta):
    rng = np.random.default_rng(int(theta * 1e6) % 2**32)
    for axis in _axes(rng):
        R = Rotation.from_rotvec(theta * axis).as_matrix()
        r = np.array(LOG(R)).ravel()
        assert _same_rotation_vector(r, theta * axis) < 1e-9 + 1e-7 * (theta > 3.14159), \
            (theta, axis, r)
        assert np.abs(np.array(EXP(theta * axis)) - R).max() < 1e-15 * 8
        assert np.abs(np.array(EXP(r)) - R).max() < 1e-12  # log then exp: the same R
        assert np.linalg.norm(r) <= np.pi + 1e-12


def test_log_of_random_rotations_is_scipys():
    for R in Rotation.random(500, random_state=1).as_matrix():
        ref = Rotation.from_matrix(R).as_rotvec()
        assert _same_rotation_vector(np.array(LOG(R)).ravel(), ref) < 1e-12


def test_left_jacobian_inverse_is_the_derivative_of_log():
    """d/dt log(exp([w] t) E) at t = 0 is J_l^-1(log E) w (central differences)."""
    rng = np.random.default_rng(3)
    for theta in (1e-7, 1e-3, 0.09, 0.11, 1.0, 2.5, 3.0):
        e = theta * _axes(rng)[-1]
        E = Rotation.from_rotvec(e).as_matrix()
        w = rng.normal(size=3)
        h = 1e-6
        plus = np.array(LOG(Rotation.from_rotvec(h * w).as_matrix() @ E)).ravel()
        minus = np.array(LOG(Rotation.from_rotvec(-h * w).as_matrix() @ E)).ravel()
        fd = (plus - minus) / (2 * h)
        assert np.abs(np.array(JLINV(e)) @ w - fd).max() < 1e-8, theta


def _frames(t: float, p: dict) -> tuple[np.ndarray, ...]:
    """x, x_dot, x_d, x_dot_d of a tool and a desired frame both turning and moving."""
    R = Rotation.from_rotvec(t * p["w"]).as_matrix() @ p["R0"]
    R_d = Rotation.from_rotvec(t * p["w_d"]).as_matrix() @ p["R_d0"]
    x = np.concatenate([p["p0"] + t * p["v"], Rotation.from_matrix(R).as_rotvec()])
    x_d = np.concatenate([p["p_d0"] + t * p["v_d"], Rotation.from_matrix(R_d).as_rotvec()])
    return (x, np.concatenate([p["v"], p["w"]]), x_d, np.concatenate([p["v_d"], p["w_d"]]))


@pytest.mark.parametrize("gap", [1e-5, 0.05, 0.5, 2.0, 3.0])
def test_task_error_rate_is_the_derivative_of_the_error(gap):
    """Delta x_dot is d/dt Delta x exactly (central differences), for errors from tiny to
    near pi; and Delta x is log(R R_d^T) (SciPy) whatever the rotation vectors' signs."""
    rng = np.random.default_rng(int(gap * 1000))
    R0 = Rotation.random(random_state=int(gap * 7)).as_matrix()
    axis = _axes(rng)[-2]
    p = dict(R0=R0, R_d0=Rotation.from_rotvec(gap * axis).as_matrix().T @ R0,
             w=rng.normal(size=3), w_d=rng.normal(size=3), p0=rng.normal(size=3),
             p_d0=rng.normal(size=3), v=rng.normal(size=3), v_d=rng.normal(size=3))
    x, x_dot, x_d, x_dot_d = _frames(0.0, p)
    dx, dx_dot = (np.array(o).ravel() for o in ERR(x, x_dot, x_d, x_dot_d))
    R, R_d = p["R0"], p["R_d0"]
    assert _same_rotation_vector(dx[3:], Rotation.from_matrix(R @ R_d.T).as_rotvec()) < 1e-12
    np.testing.assert_allclose(dx[:3], x[:3] - x_d[:3], atol=1e-15)
    h = 1e-6
    plus = np.array(ERR(*_frames(h, p))[0]).ravel()
    minus = np.array(ERR(*_frames(-h, p))[0]).ravel()
    np.testing.assert_allclose(dx_dot, (plus - minus) / (2 * h), atol=2e-7)


def test_error_rate_has_the_lyapunov_identity():
    """e . d/dt e = e . (w - w_d) exactly (docs/controllers.md, eq. P3): J_l^-1(e)^T e =
    e and E^T e = e, so V = |Delta x|^2 / 2 changes as for a position task."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        x, x_d = rng.normal(size=6), rng.normal(size=6)
        x[3:] *= 3.0 / max(1.0, np.linalg.norm(x[3:]))
        x_dot, x_dot_d = rng.normal(size=6), rng.normal(size=6)
        dx, dx_dot = (np.array(o).ravel() for o in ERR(x, x_dot, x_d, x_dot_d))
        lhs, rhs = dx[3:] @ dx_dot[3:], dx[3:] @ (x_dot[3:] - x_dot_d[3:])
        assert abs(lhs - rhs) < 1e-12 * max(1.0, abs(rhs)), (lhs, rhs)
