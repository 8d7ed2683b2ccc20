"""Task-space kinematics: x = f(q; a_k), J(q; a_k), J_dot(q, q_dot; a_k), Y_k, y_0.

docs/controllers.md, "Notation": J(q; a_k) v = Y_k(q, v) a_k + y_0(v). Every position is a
sum of rotations times lengths, so J is affine in a_k and the split is exact; the
generator checks this (a nonzero second derivative is an internal error).
"""

from __future__ import annotations

from dataclasses import dataclass

import symengine as se
import sympy as sp

from contract.task import PLANAR_ANGLE, POSITION

from .. import spatial
from ..spatial import SYMPY
from ..spec import RobotSpec
from .engine import ToEngine, ToSympy
from .frames import (
    JointFrame,
    exact_angle,
    joint_frames,
    length_symbols,
    rot_z,
    rpy,
    tool_point,
    trans,
)


@dataclass(frozen=True)
class Kinematics:
    q: sp.Matrix  # n x 1 joint coordinates
    q_dot: sp.Matrix  # n x 1
    v: sp.Matrix  # n x 1, a joint-space vector multiplied by J (q_dot_r in the controllers)
    a_k: sp.Matrix  # p_k x 1 symbols of the uncertain lengths
    lengths: dict  # every named length -> symbol (uncertain) or exact number
    frames: list  # JointFrame per joint
    link_poses: list  # 4x4 world <- frame i, i = 1..n
    x: sp.Matrix  # m x 1 task coordinates
    J: sp.Matrix  # m x n
    J_dot: sp.Matrix  # m x n
    Y_k: sp.Matrix  # m x p_k
    y_0: sp.Matrix  # m x 1
    R: sp.Matrix | None = None  # 3 x 3 tool orientation (world <- last link), pose tasks


def _planar_poses(frames: list[JointFrame], lengths: dict, q: sp.Matrix) -> list[sp.Matrix]:
    """Planar chains compose angles by addition: R(q1) R(q2) = R(q1 + q2).

    Building poses from the summed angle keeps cos(q1 + q2) as one term instead of
    cos q1 cos q2 - sin q1 sin q2, which halves the trigonometric work downstream.
    """
    poses = []
    angle = sp.Integer(0)
    origin = sp.Matrix([0, 0, 0])
    for i, frame in enumerate(frames, start=1):
        if i > 1:
            origin = origin + rot_z(angle)[:3, :3] * sp.Matrix([lengths[f"l{i - 1}"], 0, 0])
        if frame.revolute:
            angle = angle + q[i - 1] + frame.offset
        else:
            origin = origin + rot_z(angle)[:3, :3] * sp.Matrix([q[i - 1] + frame.offset, 0, 0])
        pose = rot_z(angle)
        pose[:3, 3] = origin
        poses.append(pose)
    return poses


def link_poses(spec: RobotSpec, frames: list[JointFrame], lengths: dict,
               q: sp.Matrix) -> list[sp.Matrix]:
    """World pose (4x4) of every link frame."""
    if spec.convention == "planar":
        return _planar_poses(frames, lengths, q)
    poses = []
    pose = sp.eye(4)
    for i, frame in enumerate(frames):
        pose = pose * frame.transform(q[i])
        poses.append(pose)
    return poses


def planar_orientation(frames: list[JointFrame], q: sp.Matrix) -> sp.Expr:
    """phi = sum of revolute angles (with offsets): the planar tool's heading."""
    return sum((q[i] + f.offset for i, f in enumerate(frames) if f.revolute), sp.Integer(0))


def rotation_vector(R: sp.Matrix) -> sp.Matrix:
    """log R = theta / (2 sin theta) vee(R - R^T), theta = acos((tr R - 1) / 2): the
    textbook formula, exact for 0 < theta < pi. It is the truth the kernels are checked
    against; the kernels themselves branch around theta = 0 and pi (numeric.rotation)."""
    theta = sp.acos((R.trace() - 1) / 2)
    vee = sp.Matrix([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return vee * (theta / (2 * sp.sin(theta)))


def skew(w: sp.Matrix) -> sp.Matrix:
    """[w]x, the cross-product matrix: [w]x v = w x v (generator.spatial's, in SymPy)."""
    return spatial.skew(SYMPY, w)


def rotation_matrix(r: sp.Matrix) -> sp.Matrix:
    """exp([r]x) = I + (sin t / t) [r]x + ((1 - cos t) / t^2) [r]x^2, t = |r| (Rodrigues)."""
    t = sp.sqrt(r.dot(r))
    K = skew(r)
    return sp.eye(3) + (sp.sin(t) / t) * K + ((1 - sp.cos(t)) / t**2) * K * K


def angular_jacobian(frames: list[JointFrame], poses: list[sp.Matrix]) -> sp.Matrix:
    """J_w (3 x n), w = J_w q_dot in world axes: column i is joint i's world axis when it
    is revolute, zero when prismatic. The motion is about the axis of the frame after
    ``pre`` (z for every revolute joint, frames.py), so that axis is read off the pose
    of frame i-1 times ``pre``; no length enters it, so the orientation rows of Y_k
    vanish and those of y_0 are J_w v."""
    cols = []
    for i, frame in enumerate(frames):
        if not frame.revolute:
            cols.append(sp.zeros(3, 1))
            continue
        before = (poses[i - 1] if i else sp.eye(4)) * frame.pre
        cols.append(before[:3, :3] * frame.axis)
    return sp.Matrix.hstack(*cols)


def derive_kinematics(spec: RobotSpec) -> Kinematics:
    """FK, Jacobian, its time derivative and the kinematic regressor of the task."""
    n = spec.n
    q = sp.Matrix(sp.symbols(f"q1:{n + 1}", real=True))
    q_dot = sp.Matrix(sp.symbols(f"q_dot1:{n + 1}", real=True))
    v = sp.Matrix(sp.symbols(f"v1:{n + 1}", real=True))
    lengths = length_symbols(spec)
    a_k = sp.Matrix([lengths[name] for name in spec.uncertain])
    frames = joint_frames(spec, lengths)
    poses = link_poses(spec, frames, lengths, q)
    tip = poses[-1] * tool_point(spec, lengths)

    coords = []
    for coord in spec.task:
        if coord == PLANAR_ANGLE:
            coords.append(planar_orientation(frames, q))
        elif coord in POSITION:
            coords.append(tip["xyz".index(coord)])
    x = sp.Matrix(coords)
    # the derivatives in SymEngine (engine.py: SymPy's diff and subs took 9 of the 10 s
    # of a 6-DOF chain's kinematics), back in SymPy over the same symbols
    into, back = ToEngine(), ToSympy([*q, *q_dot, *v, *a_k])
    q_e, qd_e, v_e = into.matrix(q), into.matrix(q_dot), into.matrix(v)
    J_e = into.matrix(x).jacobian(q_e)
    R = None
    if spec.orientation:
        # x ends in log R (docs/controllers.md, "Pose task"); its rows of J are not the
        # derivative of log R but the angular velocity's: x_dot = [p_dot; w] = J q_dot
        R = poses[-1][:3, :3]
        if any(a.value for a in spec.tool_rpy):  # the tool frame's, not the last link's
            R = R * rpy(*(exact_angle(a) for a in spec.tool_rpy))[:3, :3]
        x = x.col_join(rotation_vector(R))
        J_e = J_e.col_join(into.matrix(angular_jacobian(frames, poses)))
    # J_dot = sum_j (dJ/dq_j) q_dot_j: the total time derivative along the motion
    J_dot_e = se.zeros(J_e.rows, J_e.cols)
    for j in range(n):
        J_dot_e += J_e.diff(q_e[j]) * qd_e[j]
    Jv_e = J_e * v_e
    J, J_dot = back.matrix(J_e), back.matrix(J_dot_e)
    if len(a_k):
        a_k_e = into.matrix(a_k)
        Y_k = back.matrix(Jv_e.jacobian(a_k_e))
        y_0 = back.matrix(Jv_e.subs({s: 0 for s in a_k_e}))
        if Y_k.free_symbols & set(a_k):
            raise AssertionError("J is not affine in a_k: an uncertain parameter is not a length")
    else:
        Y_k = sp.zeros(x.shape[0], 0)
        y_0 = back.matrix(Jv_e)
    return Kinematics(q=q, q_dot=q_dot, v=v, a_k=a_k, lengths=lengths,
                      frames=frames, link_poses=poses, x=x, J=J,
                      J_dot=J_dot, Y_k=Y_k, y_0=y_0, R=R)


__all__ = ["Kinematics", "angular_jacobian", "derive_kinematics", "link_poses",
           "rotation_matrix", "rotation_vector", "skew", "trans"]
