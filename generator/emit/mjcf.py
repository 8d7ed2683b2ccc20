"""mujoco.xml: the spec's arm as a MuJoCo model (MJCF), for closed loops against an
engine the derivation did not make (``hil-run sil --plant mujoco``).

The body tree follows the spec's own joint frames (symbolic/frames.py): each joint's
transform is ``pre * motion(q) * post``, so MuJoCo's body i is frame i-1 carried by
``pre`` and the joint's motion (the joint sits at the body's origin, along its z axis,
or its x axis for a planar slider), and the spec's frame i is body i carried on by
``post``. Link i's COM and inertia, given in frame i, are moved into body i through
``post``; so are the tool frame (site ``tool``) and the payload (body ``payload``, a
point mass welded to the last link whose mass a run may change). A joint's angle
offset is folded into the body's resting pose (MuJoCo's q = 0 is the spec's).

Friction: the viscous term is the joint's ``damping``; the Coulomb term (sign, or
tanh(q_dot / width)) and the torque offset have no MuJoCo element, so they are custom
numerics (``coulomb``, ``coulomb_width``, ``torque_offset``) that the runner applies
as passive forces at every stage of MuJoCo's integrator. Joint limits are written as
ranges, but not enforced (``limited="false"``): a stop is a scenario's choice
(``plant.unmodeled.joint_limits: stops``). No geoms: no contact unless a scenario adds
one, and no inertia from shapes.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..spec import RobotSpec
from ..symbolic.frames import exact, exact_angle, joint_frames, rpy, tool_point
from .environment import template_env, version

MJCF_FILE = "mujoco.xml"
# MuJoCo refuses a moving body below 1e-15 kg or kg m^2 (mjMINVAL); a spec may have
# massless links between joints (a URDF's frames, PUMA's waist). The compiler raises
# such values to this bound, which moves no torque by more than ~1e-12 N m.
BOUND = 1e-12


def _number(x: float) -> str:
    """The shortest text that reads back as the same float."""
    x = float(x)
    return "0" if x == 0 else repr(x)


def _vector(v) -> str:
    return " ".join(_number(x) for x in v)


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of rotation matrix R (Shepperd's method: the
    largest of the four squared components first, so no division by a small one)."""
    t = np.trace(R)
    cands = [t, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        w = np.sqrt(1 + t) / 2
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
             (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        i, j, m = k - 1, k % 3, (k + 1) % 3
        s = np.sqrt(1 + 2 * R[i, i] - t) / 2
        q = [0.0] * 4
        q[0] = (R[m, j] - R[j, m]) / (4 * s)
        q[1 + i] = s
        q[1 + j] = (R[j, i] + R[i, j]) / (4 * s)
        q[1 + m] = (R[m, i] + R[i, m]) / (4 * s)
    q = np.array(q, float)
    return q / np.linalg.norm(q) * (1 if q[0] >= 0 else -1)


def _numeric(M: sp.Matrix) -> np.ndarray:
    return np.array(M.evalf(30).tolist(), dtype=float)


def _pose(T: np.ndarray) -> dict:
    return {"pos": _vector(T[:3, 3]), "quat": _vector(_quat(T[:3, :3]))}


def _inertia(I: np.ndarray) -> dict:  # noqa: N803
    """MJCF's attributes for inertia tensor I about the COM: diaginertia where it is
    diagonal; fullinertia where it is positive definite; else its principal axes (a
    rod's zero moment about its own axis is not positive definite)."""
    I = (I + I.T) / 2  # noqa: N806
    if not np.any(I - np.diag(np.diag(I))):
        return {"diaginertia": _vector(np.diag(I))}
    w, V = np.linalg.eigh(I)
    if w[0] > BOUND:
        return {"fullinertia": _vector([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2],
                                        I[1, 2]])}
    if np.linalg.det(V) < 0:
        V[:, 2] = -V[:, 2]
    return {"diaginertia": _vector(np.clip(w, 0.0, None)), "quat": _vector(_quat(V))}


def _bodies(spec: RobotSpec) -> tuple[list[dict], np.ndarray]:
    """Each body's pose in its parent, joint and inertial; and the last link's frame in
    the last body (``post`` of the last joint)."""
    lengths = {name: exact(v) for name, v in spec.kinematic_values().items()}
    frames = joint_frames(spec, lengths)
    bodies, carry = [], np.eye(4)  # carry: frame i-1 in body i-1 (post of joint i-1)
    for link, f in zip(spec.links, frames, strict=True):
        rest = _numeric(f.motion(sp.Integer(0)))  # the offset, at q = 0
        post = _numeric(f.post)
        R = post[:3, :3]
        com = post[:3, :3] @ np.array(link.com, float) + post[:3, 3]
        axis = _numeric(f.axis).ravel()
        rng = link.limits.position
        bodies.append({
            "name": link.name, "joint": link.joint_label,
            "type": "hinge" if link.joint == "revolute" else "slide",
            "axis": _vector(axis), **_pose(carry @ _numeric(f.pre) @ rest),
            "range": _vector(rng) if rng else None,
            "damping": _number(link.viscous) if link.viscous else None,
            "mass": _number(link.mass), "com": _vector(com),
            "inertia": _inertia(R @ np.array(link.inertia, float) @ R.T),
            "torque": _number(link.limits.torque) if link.limits.torque else None,
        })
        carry = post
    return bodies, carry


def render_mjcf(spec: RobotSpec) -> str:
    """The text of mujoco.xml for ``spec`` (its true lengths and inertias)."""
    bodies, post = _bodies(spec)
    lengths = {name: exact(v) for name, v in spec.kinematic_values().items()}
    tool = post @ np.array(_numeric(tool_point(spec, lengths)).ravel(), float)
    tool_R = post[:3, :3] @ _numeric(rpy(*(exact_angle(a) for a in spec.tool_rpy)))[:3, :3]
    payload = None
    if spec.payload is not None:
        p = post[:3, :3] @ np.array(spec.payload.position, float) + post[:3, 3]
        payload = {"pos": _vector(p), "mass": _number(spec.payload.mass)}
    links = spec.links
    custom = {}
    if any(lk.coulomb for lk in links):
        custom["coulomb"] = _vector([lk.coulomb for lk in links])
        custom["coulomb_width"] = _vector([lk.coulomb_width for lk in links])
    if any(lk.torque_offset for lk in links):
        custom["torque_offset"] = _vector([lk.torque_offset or 0.0 for lk in links])
    return template_env().get_template("mujoco.xml.j2").render(
        spec=spec, version=version(), bodies=bodies, bound=_number(BOUND),
        gravity=_vector(spec.gravity), tool={"pos": _vector(tool[:3]),
                                             "quat": _vector(_quat(tool_R))},
        payload=payload, custom=custom)
