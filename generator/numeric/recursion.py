"""The numeric Newton-Euler recursion built directly in CasADi SX, for the plant's
inverse dynamics and gravity kernels (M and C: ``composite_sx``, on the same joint
transforms).

Why not translate SymPy's tau: SymPy distributes every numeric factor over sums
(2.0 (a + b) becomes 2.0 a + 2.0 b) and multiplies numeric 6 x 6 inertias into
symbolic vectors entry by entry, so the translated tree of the PUMA's inverse dynamics
costs 1154 mul. Built in SX, the recursion keeps its factored form (constants fold, 0
and 1 vanish at construction, CSE shares the rest): the operation count of a
hand-written recursive Newton-Euler. The SymPy tau stays the truth it is tested
against (SymPy numeric == CasADi in tests/test_codegen.py and ``codegen verify``).

Same conventions and equations as ``newton_euler``: spatial vectors [omega; v] in
link coordinates, a_i = X_i a_{i-1} + S_i w_i + v_i x S_i v_r_i, body force
I a + 1/2 [v x* (I u) + u x* (I v) - I (v x u)], which is v x* I v when u = v.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
import sympy as sp

from ..symbolic.frames import JointFrame
from ..symbolic.newton_euler import motion_subspace
from .casadi_bridge import SympyToCasadi


def _skew(p) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -p[2], p[1]), ca.horzcat(p[2], 0, -p[0]),
                      ca.horzcat(-p[1], p[0], 0))


def crm(m: ca.SX) -> ca.SX:
    """m x (.) for motions, as a 6 x 6 matrix (newton_euler.crm)."""
    w, v = _skew(m[:3]), _skew(m[3:])
    return ca.vertcat(ca.horzcat(w, ca.SX.zeros(3, 3)), ca.horzcat(v, w))


def crf(m: ca.SX) -> ca.SX:
    """m x* (.) for forces, -crm(m)^T."""
    return -crm(m).T


def _plucker(T: ca.SX) -> ca.SX:
    """X_{B<-A} from B's pose T (4 x 4) in A, as in newton_euler.plucker."""
    Rt = T[:3, :3].T
    return ca.vertcat(ca.horzcat(Rt, ca.SX.zeros(3, 3)),
                      ca.horzcat(-ca.mtimes(Rt, _skew(T[:3, 3])), Rt))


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
            self.factors.append(_plucker(T))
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


def recursion_sx(frames: Sequence[JointFrame], inertias: Sequence[np.ndarray | ca.SX],
                 gravity: np.ndarray, q: ca.SX, q_dot: ca.SX, v: ca.SX | None, w: ca.SX,
                 q_symbols: sp.Matrix, trig: dict | None = None,
                 transforms: tuple | None = None) -> ca.SX:
    """tau = M(q) w + C(q, q_dot) v + G(q) (v None: the standard v = q_dot).
    ``trig``: q_i symbol -> (cos q_i, sin q_i) nodes (see SympyToCasadi);
    ``transforms``: joint_transforms_sx(frames, q, ...) when the caller has them."""
    n = len(frames)
    Xs, Ss = transforms or joint_transforms_sx(frames, q, q_symbols, trig)
    v_prev = u_prev = ca.SX.zeros(6, 1)
    a_prev = ca.vertcat(ca.SX.zeros(3, 1), -ca.DM(gravity))  # base accelerates against g
    forces = []
    for i in range(n):
        X, S = Xs[i], Ss[i]
        v_i = X.motion(v_prev) + S * q_dot[i]
        if v is None:
            u_i = v_i
            a_i = X.motion(a_prev) + S * w[i] + ca.mtimes(crm(v_i), S * q_dot[i])
        else:
            u_i = X.motion(u_prev) + S * v[i]
            a_i = X.motion(a_prev) + S * w[i] + ca.mtimes(crm(v_i), S * v[i])
        I = inertias[i] if isinstance(inertias[i], ca.SX) else ca.DM(inertias[i])
        Iv = ca.mtimes(I, v_i)
        if v is None:
            f = ca.mtimes(I, a_i) + ca.mtimes(crf(v_i), Iv)
        else:
            Iu = ca.mtimes(I, u_i)
            f = (ca.mtimes(I, a_i) + 0.5 * (ca.mtimes(crf(v_i), Iu) + ca.mtimes(crf(u_i), Iv))
                 - 0.5 * ca.mtimes(I, ca.mtimes(crm(v_i), u_i)))
        forces.append(f)
        v_prev, u_prev, a_prev = v_i, u_i, a_i
    tau = [None] * n
    F = ca.SX.zeros(6, 1)
    for i in reversed(range(n)):
        F = forces[i] + (Xs[i + 1].force_back(F) if i + 1 < n else 0)
        tau[i] = ca.mtimes(Ss[i].T, F)
    return ca.vertcat(*tau)
