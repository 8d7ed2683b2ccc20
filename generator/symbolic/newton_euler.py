"""Recursive Newton-Euler in spatial vectors, in the Slotine-Li form (SymPy side; the
algebra and both passes are ``generator.spatial``'s, shared with the CasADi kernels).

One recursion serves two purposes:

- with symbolic link parameters it yields the regressor Y_full(q, q_dot, v, w) of the
  standard inertial parameters, column by column (6 x 10 blocks per link);
- with numeric link parameters it yields tau = M(q) w + C(q, q_dot) v + G(q) directly,
  the cheap recursive path to the products the controllers and the plant need.

Spatial conventions (Featherstone): motion vectors [omega; v], force vectors [n; f],
all in body (link-frame) coordinates; X_i maps frame i-1 motion to frame i.

Christoffel consistency. For v != q_dot the body term cannot be the usual v x* I v;
the body factorisation (Echeandia & Wensing 2021, "Numerical methods to compute the
Coriolis matrix and Christoffel symbols for rigid-body systems")

    B(v) u = 1/2 [ v x* (I u) + u x* (I v) - I (v x u) ]

with the reference acceleration a_i = X_i a_{i-1} + S_i w_i + v_i x S_i q_dot_r_i (the
world-frame J_dot v: the joint axis is carried by the actual motion)
gives exactly the C built from Christoffel symbols of M, so M_dot - 2C is skew. The
test suite checks this against an independent Lagrange derivation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import sympy as sp

from .. import spatial
from ..spatial import SYMPY, Algebra
from .frames import JointFrame

PARAM_NAMES = ("m", "hx", "hy", "hz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")


def plucker(T: sp.Matrix) -> sp.Matrix:
    """Motion transform X_{B<-A} from B's pose T (4x4) expressed in A."""
    return spatial.plucker(SYMPY, T[:3, :3], T[:3, 3])


def inertia_regressor(x, alg: Algebra = SYMPY):
    """K(x) with I x = K(x) pi, pi = [m, h, Ixx, Ixy, Ixz, Iyy, Iyz, Izz] about the origin.

    n = I_o omega + h x v,  f = m v + omega x h.
    """
    wx, wy, wz, vx, vy, vz = (x[k] for k in range(6))
    return alg.matrix([
        # m    hx    hy    hz   Ixx Ixy Ixz Iyy Iyz Izz
        [0, 0, vz, -vy, wx, wy, wz, 0, 0, 0],
        [0, -vz, 0, vx, 0, wx, 0, wy, wz, 0],
        [0, vy, -vx, 0, 0, 0, wx, 0, wy, wz],
        [vx, 0, -wz, wy, 0, 0, 0, 0, 0, 0],
        [vy, wz, 0, -wx, 0, 0, 0, 0, 0, 0],
        [vz, -wy, wx, 0, 0, 0, 0, 0, 0, 0],
    ])


def spatial_inertia(pi: Sequence[sp.Expr]) -> sp.Matrix:
    """6x6 spatial inertia about the frame origin from the 10 standard parameters."""
    return spatial.spatial_inertia(SYMPY, pi)


def motion_subspace(frame: JointFrame) -> sp.Matrix:
    """S_i in body coordinates: the joint axis carried through the constant ``post``."""
    joint = (sp.Matrix.vstack(frame.axis, sp.zeros(3, 1)) if frame.revolute
             else sp.Matrix.vstack(sp.zeros(3, 1), frame.axis))
    return plucker(frame.post) * joint


def joint_transforms(frames: Sequence[JointFrame], q: sp.Matrix
                     ) -> tuple[list[sp.Matrix], list[sp.Matrix]]:
    """X_i (Plucker transform of joint i) and S_i: shared by every pass of the recursion."""
    return ([plucker(f.transform(q[i])) for i, f in enumerate(frames)],
            [motion_subspace(f) for f in frames])


class _BlockTransform:
    """A joint's X applied to a list of force blocks (one per outboard link)."""

    def __init__(self, X):
        self.X = X

    def motion(self, m):
        return self.X * m

    def force_back(self, blocks):
        Xt = self.X.T
        return [Xt * b for b in blocks]


def slotine_li_recursion(frames: Sequence[JointFrame], q: sp.Matrix, q_dot, v, w, gravity,
                         body_force: Callable[[int, Any, Any, Any], Any],
                         transforms: tuple[list, list] | None = None,
                         alg: Algebra = SYMPY) -> Any:
    """tau-like rows: S_i^T (sum of body forces outboard of joint i, in frame i).

    ``body_force(i, a_i, v_i, u_i)`` returns link i's force (6 x k: a regressor block
    or a 6 x 1 numeric force). Returns the n x K stack, K = total columns, each link's
    force in its own columns (a regressor keeps the links apart). ``alg`` is the scalar
    type (SymPy, or SymEngine with every input converted by ``engine.to_engine``).
    """
    Xs, Ss = transforms if transforms is not None else joint_transforms(frames, q)
    Ts = [_BlockTransform(X) for X in Xs]
    a0 = alg.matrix([[0], [0], [0], [-gravity[0]], [-gravity[1]], [-gravity[2]]])
    forces = [body_force(i, a_i, v_i, u_i)
              for i, a_i, v_i, u_i in spatial.forward_pass(alg, Ts, Ss, q_dot, v, w, a0)]
    widths = [f.shape[1] for f in forces]
    offsets = [sum(widths[:i]) for i in range(len(forces))]
    rows = alg.zeros(len(forces), sum(widths))
    for i, blocks in spatial.backward_pass(
            Ts, forces, lambda i, f, carried: [f] + (carried or [])):
        St = alg.T(Ss[i])
        for j, block in enumerate(blocks, start=i):
            row = St * block
            for c in range(widths[j]):
                rows[i, offsets[j] + c] = row[0, c]
    return rows


def regressor_force(a, v, u, alg: Algebra = SYMPY):
    """Link force as a 6x10 regressor: K(a) + B(v) u in regressor form."""
    K = lambda x: inertia_regressor(x, alg)  # noqa: E731
    return (K(a) + alg.half * (alg.mul(spatial.crf(alg, v), K(u))
                               + alg.mul(spatial.crf(alg, u), K(v)))
            - alg.half * K(alg.mul(spatial.crm(alg, v), u)))


def numeric_force(I, a, v, u, alg: Algebra = SYMPY):
    """Link force I a + B(v) u with a numeric spatial inertia."""
    return spatial.body_force(alg, I, a, v, u)
