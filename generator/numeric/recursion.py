"""The numeric Newton-Euler recursion built directly in CasADi SX, for the plant's
inverse dynamics and gravity kernels (M and C: ``composite_sx``, on the same joint
transforms).

Why not translate SymPy's tau: SymPy distributes every numeric factor over sums
(2.0 (a + b) becomes 2.0 a + 2.0 b) and multiplies numeric 6 x 6 inertias into
symbolic vectors entry by entry, so the translated tree of the PUMA's inverse dynamics
costs 1154 mul. Built in SX, the recursion keeps its factored form (constants fold, 0
and 1 vanish at construction, CSE shares the rest): the operation count of a
hand-written recursive Newton-Euler. The SymPy tau stays the truth it is tested
against (SymPy numeric == CasADi in tests/emit/test_codegen.py and ``codegen verify``).

The algebra, the body force and both passes are ``generator.spatial``'s, the same
code the SymPy model runs (with ``SX`` below as the algebra), so the two derivations
differ only in their scalar type.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
import sympy as sp

from .. import spatial
from ..symbolic.frames import JointFrame
from ..symbolic.newton_euler import motion_subspace
from .casadi_bridge import SympyToCasadi


class SXAlgebra(spatial.Algebra):
    """generator.spatial's constructors for CasADi SX (constants fold at construction)."""

    half = 0.5

    def matrix(self, rows):
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])

    def zeros(self, rows, cols):
        return ca.SX.zeros(rows, cols)

    def eye(self, size):
        return ca.SX.eye(size)

    def blocks(self, a, b, c, d):
        return ca.vertcat(ca.horzcat(a, b), ca.horzcat(c, d))

    def mul(self, a, b):
        return ca.mtimes(a, b)


SX = SXAlgebra()


def crm(m: ca.SX) -> ca.SX:
    """m x (.) for motions, as a 6 x 6 matrix."""
    return spatial.crm(SX, m)


def crf(m: ca.SX) -> ca.SX:
    """m x* (.) for forces, -crm(m)^T."""
    return spatial.crf(SX, m)


class JointTransform:
    """X_{i<-i-1} of a joint kept as its factors X(post) X(motion(q)) X(pre).

    Why factors: a frame is pre * motion(q) * post (frames.py) with constant pre and
    post, so each factor is either constant (its zeros and ones fold away) or a
    rotation about z (4 products per 3-vector). Applied one after the other, X m
    costs about 12 products instead of the 27 of the multiplied-out matrix, whose
    entries are products of the joint's cosines with the constant offsets.

    ``poses`` keeps each factor's pose (R, p) in the frame before it, and whether it is
    the joint's rotation about z, for the inertia transforms of ``composite_sx``.
    """

    def __init__(self, frame: JointFrame, tr: SympyToCasadi, q_symbol: sp.Symbol):
        parts = ((frame.pre, False), (frame.motion(q_symbol), frame.revolute),
                 (frame.post, False))
        self.factors: list[ca.SX] = []  # Plucker matrices, applied first to last
        self.poses: list[tuple[ca.SX, ca.SX, bool]] = []  # (R, p, rotation about z)
        for T_sym, about_z in parts:
            if T_sym == sp.eye(4):
                continue
            T = tr.matrix(T_sym)
            self.factors.append(spatial.plucker(SX, T[:3, :3], T[:3, 3]))
            self.poses.append((T[:3, :3], T[:3, 3], about_z))

    def motion(self, m: ca.SX) -> ca.SX:
        """X m for a motion vector (or the columns of a matrix)."""
        for X in self.factors:
            m = ca.mtimes(X, m)
        return m

    def force_back(self, f: ca.SX) -> ca.SX:
        """X^T f: a force in frame i carried back to frame i-1."""
        for X in reversed(self.factors):
            f = ca.mtimes(X.T, f)
        return f


def joint_transforms_sx(frames: Sequence[JointFrame], q: ca.SX, q_symbols: sp.Matrix,
                        trig: dict | None = None) -> tuple[list[JointTransform], list[ca.DM]]:
    """X_i and S_i of every joint (as newton_euler.joint_transforms, in SX)."""
    n = len(frames)
    tr = SympyToCasadi({q_symbols[i]: q[i] for i in range(n)}, trig)
    Xs = [JointTransform(f, tr, q_symbols[i]) for i, f in enumerate(frames)]
    Ss = [ca.DM(np.array(motion_subspace(f), dtype=float)) for f in frames]
    return Xs, Ss


def forward_sx(frames: Sequence[JointFrame], gravity: np.ndarray, q: ca.SX, q_dot: ca.SX,
               v: ca.SX | None, w: ca.SX, q_symbols: sp.Matrix, trig: dict | None = None,
               transforms: tuple | None = None) -> tuple[tuple, list]:
    """The transforms and the forward pass's (i, a_i, v_i, u_i) of ``recursion_sx``: they
    do not depend on the inertias, so a caller trying many inertias builds them once."""
    transforms = transforms or joint_transforms_sx(frames, q, q_symbols, trig)
    Xs, Ss = transforms
    a0 = ca.vertcat(ca.SX.zeros(3, 1), -ca.DM(gravity))  # base accelerates against g
    return transforms, list(spatial.forward_pass(SX, Xs, Ss, q_dot, v, w, a0))


def recursion_sx(frames: Sequence[JointFrame], inertias: Sequence[np.ndarray | ca.SX],
                 gravity: np.ndarray, q: ca.SX, q_dot: ca.SX, v: ca.SX | None, w: ca.SX,
                 q_symbols: sp.Matrix, trig: dict | None = None,
                 transforms: tuple | None = None, forward: tuple | None = None) -> ca.SX:
    """tau = M(q) w + C(q, q_dot) v + G(q) (v None: the standard v = q_dot).
    ``trig``: q_i symbol -> (cos q_i, sin q_i) nodes (see SympyToCasadi);
    ``transforms``: joint_transforms_sx(frames, q, ...) when the caller has them;
    ``forward``: forward_sx(...) of the same arguments, likewise."""
    (Xs, Ss), passes = forward or forward_sx(frames, gravity, q, q_dot, v, w, q_symbols, trig,
                                             transforms)
    forces = []
    for i, a_i, v_i, u_i in passes:
        I = inertias[i] if isinstance(inertias[i], ca.SX) else ca.DM(inertias[i])
        forces.append(spatial.body_force(SX, I, a_i, v_i, None if v is None else u_i))
    tau = [None] * len(forces)
    for i, F in spatial.backward_pass(Xs, forces,
                                      lambda i, f, carried: f + (0 if carried is None
                                                                 else carried)):
        tau[i] = ca.mtimes(Ss[i].T, F)
    return ca.vertcat(*tau)
