"""Link frames: each joint's transform split as ``pre * joint(q) * post``.

Conventions (``RobotSpec.convention``):

- ``dh`` (standard, distal frames): T = Rz(theta) Tz(d) Tx(a) Rx(alpha); frame i sits
  at the far end of link i; link i's COM and inertia are given in frame i.
- ``mdh`` (Craig, proximal frames): T = Rx(alpha) Tx(a) Rz(theta) Tz(d), where row i
  holds alpha_{i-1}, a_{i-1}; frame i sits on joint i.
- ``planar``: frame i sits on joint i with x along link i: T = Tx(l_{i-1}) Rz(q_i + offset)
  (revolute) or Tx(l_{i-1}) Tx(q_i + offset) (prismatic, sliding along the link).
- ``urdf`` (URDF's frames): T = T(xyz_i) R(rpy_i) motion(q_i): joint i's origin in link
  i-1's frame, R(rpy) = Rz(yaw) Ry(pitch) Rx(roll), then the rotation about (or
  translation along) the joint's axis; link i's frame is the joint's. A revolute axis a
  other than z is turned into one: pre gets R_a (z onto a) and post R_a^T, so every
  revolute motion below is Rz(q) and the recursions keep their cheap z rotations.

The joint motion is about (revolute) or along (prismatic) the ``axis`` of the joint
frame. Uncertain lengths (a_k) are SymPy symbols; every other number is exact
(decimal text -> Rational, 'pi/2' -> pi/2), so cos(pi/2) vanishes instead of
leaving 6e-17 terms that no simplifier removes.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..spec import Angle, RobotSpec


def exact(value: float) -> sp.Expr:
    """The shortest decimal of a float as an exact Rational (0.063 -> 63/1000)."""
    return sp.Rational(repr(float(value))) if value != int(value) else sp.Integer(int(value))


def exact_angle(angle: Angle) -> sp.Expr:
    text = angle.text
    if "pi" in text:
        return sp.sympify(text, rational=True)
    if text.endswith("deg"):
        return sp.Rational(text[:-3]) * sp.pi / 180
    return exact(angle.value)


def rot_x(t: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def rot_y(t: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]])


def rot_z(t: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def trans(x: sp.Expr = 0, y: sp.Expr = 0, z: sp.Expr = 0) -> sp.Matrix:
    return sp.Matrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


def rpy(roll: sp.Expr, pitch: sp.Expr, yaw: sp.Expr) -> sp.Matrix:
    """URDF's fixed-axis roll-pitch-yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    return rot_z(yaw) * rot_y(pitch) * rot_x(roll)


def z_onto(axis: sp.Matrix) -> sp.Matrix:
    """A rotation taking z onto the unit ``axis`` (Rodrigues about z x axis), exact."""
    ax, ay, az = axis
    if ax == 0 and ay == 0:
        return sp.eye(4) if az > 0 else rot_x(sp.pi)
    s = sp.sqrt(ax**2 + ay**2)  # sin of the angle from z to the axis; its cos is az
    kx, ky = -ay / s, ax / s  # the unit rotation axis z x a / |z x a|
    K = sp.Matrix([[0, 0, ky], [0, 0, -kx], [-ky, kx, 0]])
    R = sp.eye(3) + s * K + (1 - az) * K * K
    out = sp.eye(4)
    out[:3, :3] = R.applyfunc(sp.simplify)
    return out


@dataclass(frozen=True)
class JointFrame:
    """Transform from frame i-1 to frame i = pre * motion(q_i) * post."""

    pre: sp.Matrix
    revolute: bool
    axis: sp.Matrix  # unit 3-vector in the joint frame (between pre and post)
    offset: sp.Expr  # added to q_i inside the motion
    post: sp.Matrix

    def motion(self, q: sp.Symbol) -> sp.Matrix:
        value = q + self.offset
        if self.revolute:
            if self.axis[2] == 1:
                return rot_z(value)
            raise ValueError("revolute joints move about z")
        return trans(*(self.axis * value))

    def transform(self, q: sp.Symbol) -> sp.Matrix:
        return self.pre * self.motion(q) * self.post


def length_symbols(spec: RobotSpec) -> dict[str, sp.Expr]:
    """Each named length: a symbol when uncertain (an entry of a_k), else exact."""
    values = spec.kinematic_values()
    return {name: (sp.Symbol(name, real=True) if name in spec.uncertain else exact(val))
            for name, val in values.items()}


def joint_frames(spec: RobotSpec, lengths: dict[str, sp.Expr]) -> list[JointFrame]:
    """The pre/motion/post split of every joint, per the spec's convention."""
    z = sp.Matrix([0, 0, 1])
    x = sp.Matrix([1, 0, 0])
    eye = sp.eye(4)
    frames = []
    for i, link in enumerate(spec.links, start=1):
        rev = link.joint == "revolute"
        if spec.convention == "planar":
            pre = trans(lengths[f"l{i - 1}"]) if i > 1 else eye
            if rev:
                frames.append(JointFrame(pre, True, z, exact_angle(link.theta), eye))
            else:
                frames.append(JointFrame(pre, False, x, exact(link.offset), eye))
        elif spec.convention == "dh":
            a, alpha = lengths[f"a{i}"], exact_angle(link.alpha)
            if rev:
                post = trans(z=lengths[f"d{i}"]) * trans(a) * rot_x(alpha)
                frames.append(JointFrame(eye, True, z, exact_angle(link.theta), post))
            else:
                post = trans(a) * rot_x(alpha)
                frames.append(JointFrame(rot_z(exact_angle(link.theta)), False, z,
                                         exact(link.offset), post))
        elif spec.convention == "urdf":
            origin = trans(*(lengths[f"o{i}_{c}"] for c in "xyz")) * \
                rpy(*(exact_angle(a) for a in link.rpy))
            axis = sp.Matrix([exact(v) for v in link.axis])
            if rev:
                align = z_onto(axis)
                frames.append(JointFrame(origin * align, True, z, sp.Integer(0), align.T))
            else:
                frames.append(JointFrame(origin, False, axis, sp.Integer(0), eye))
        else:  # mdh
            a, alpha = lengths[f"a{i}"], exact_angle(link.alpha)
            pre = rot_x(alpha) * trans(a)
            if rev:
                frames.append(JointFrame(pre, True, z, exact_angle(link.theta),
                                         trans(z=lengths[f"d{i}"])))
            else:
                frames.append(JointFrame(pre * rot_z(exact_angle(link.theta)), False, z,
                                         exact(link.offset), eye))
    return frames


def tool_point(spec: RobotSpec, lengths: dict[str, sp.Expr]) -> sp.Matrix:
    """Tool point in the last link's frame (homogeneous 4-vector)."""
    tool = sp.Matrix([lengths["tool_x"], lengths["tool_y"], lengths["tool_z"]])
    if spec.convention == "planar":
        tool[0] += lengths[f"l{spec.n}"]
    return sp.Matrix([tool[0], tool[1], tool[2], 1])
