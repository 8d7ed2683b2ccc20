"""An independent second derivation, numeric, for tests only.

Lagrange's route, written from the spec without any generator code: homogeneous
transforms in numpy, geometric COM and angular-velocity Jacobians (z x (p - o)), central
finite differences only where a derivative of M or P is needed:
M = sum m Jv^T Jv + Jw^T R I_c R^T Jw, Christoffel symbols from finite
differences of M, and G as the gradient of the potential energy.
"""

from __future__ import annotations

import numpy as np

from generator.spec import RobotSpec


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _tr(x=0.0, y=0.0, z=0.0):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def link_poses(spec: RobotSpec, q, lengths: dict | None = None) -> list[np.ndarray]:
    L = dict(spec.kinematic_values())
    L.update(lengths or {})
    T = np.eye(4)
    poses = []
    for i, link in enumerate(spec.links, start=1):
        rev = link.joint == "revolute"
        qi = q[i - 1]
        if spec.convention == "planar":
            A = _tr(L[f"l{i - 1}"]) if i > 1 else np.eye(4)
            A = A @ (_rz(qi + link.theta.value) if rev else _tr(qi + link.offset))
        elif spec.convention == "dh":
            a, al = L[f"a{i}"], link.alpha.value
            A = (_rz(qi + link.theta.value) @ _tr(z=L[f"d{i}"]) if rev
                 else _rz(link.theta.value) @ _tr(z=qi + link.offset)) @ _tr(a) @ _rx(al)
        else:
            a, al = L[f"a{i}"], link.alpha.value
            A = _rx(al) @ _tr(a) @ (_rz(qi + link.theta.value) @ _tr(z=L[f"d{i}"]) if rev
                                    else _rz(link.theta.value) @ _tr(z=qi + link.offset))
        T = T @ A
        poses.append(T)
    return poses


def task(spec: RobotSpec, q, lengths: dict | None = None) -> np.ndarray:
    L = dict(spec.kinematic_values())
    L.update(lengths or {})
    T = link_poses(spec, q, lengths)[-1]
    tool = np.array([L["tool_x"], L["tool_y"], L["tool_z"], 1.0])
    if spec.convention == "planar":
        tool[0] += L[f"l{spec.n}"]
    p = T @ tool
    out = []
    for c in spec.task:
        if c == "phi":
            out.append(sum(q[i] + lk.theta.value for i, lk in enumerate(spec.links)
                           if lk.joint == "revolute"))
        else:
            out.append(p["xyz".index(c)])
    return np.array(out)


def _bodies(spec: RobotSpec):
    """(link index, mass, com in link frame, inertia about com) incl. the payload."""
    out = [(i, lk.mass, np.array(lk.com), np.array(lk.inertia)) for i, lk in enumerate(spec.links)]
    if spec.payload is not None:
        out.append((spec.n - 1, spec.payload.mass, np.array(spec.payload.position),
                    np.zeros((3, 3))))
    return out


def fd_jacobian(f, q, h=1e-6):
    q = np.asarray(q, float)
    cols = []
    for k in range(len(q)):
        e = np.zeros_like(q)
        e[k] = h
        cols.append((f(q + e) - f(q - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def joint_axes(spec: RobotSpec, q) -> list[tuple[np.ndarray, np.ndarray]]:
    """World (axis, point on axis) of every joint, by convention."""
    poses = link_poses(spec, q)
    out = []
    for i in range(spec.n):
        if spec.convention == "dh":
            T = poses[i - 1] if i > 0 else np.eye(4)
            axis = T[:3, 2]
        elif spec.convention == "mdh":
            T = poses[i]
            axis = T[:3, 2]
        else:  # planar: joint i sits at frame i's origin; prismatic slides along x_i
            T = poses[i]
            axis = T[:3, 2] if spec.links[i].joint == "revolute" else T[:3, 0]
        out.append((axis, T[:3, 3]))
    return out


def mass_matrix(spec: RobotSpec, q) -> np.ndarray:
    """M = sum m Jv^T Jv + Jw^T R I_c R^T Jw with geometric Jacobians."""
    n = spec.n
    M = np.zeros((n, n))
    axes = joint_axes(spec, q)
    poses = link_poses(spec, q)
    for j, m, c, I_c in _bodies(spec):
        R = poses[j][:3, :3]
        p = R @ c + poses[j][:3, 3]
        Jv, Jw = np.zeros((3, n)), np.zeros((3, n))
        for i in range(j + 1):
            z, o = axes[i]
            if spec.links[i].joint == "revolute":
                Jv[:, i], Jw[:, i] = np.cross(z, p - o), z
            else:
                Jv[:, i] = z
        M += m * Jv.T @ Jv + Jw.T @ (R @ I_c @ R.T) @ Jw
    return M


def potential(spec: RobotSpec, q) -> float:
    g = np.array(spec.gravity)
    P = 0.0
    for j, m, c, _ in _bodies(spec):
        T = link_poses(spec, q)[j]
        P -= m * g @ (T[:3, :3] @ c + T[:3, 3])
    return P


def gravity(spec: RobotSpec, q) -> np.ndarray:
    return fd_jacobian(lambda qq: np.array([potential(spec, qq)]), q)[0]


def coriolis(spec: RobotSpec, q, q_dot, h=1e-5) -> np.ndarray:
    """C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) q_dot_k."""
    dM = fd_jacobian(lambda qq: mass_matrix(spec, qq), q, h)  # [i, j, k] = dM_ij/dq_k
    c = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 0, 1))
    return np.einsum("ijk,k->ij", c, q_dot)
