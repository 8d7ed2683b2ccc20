"""M(q) and C(q, q_dot) by composite-rigid-body recursions in CasADi SX.

Both are the same dynamics as ``casadi_recursion.recursion_sx`` (tau = M w + C v + G),
regrouped so that nothing is computed once per (link, column) pair that can be
computed once per link. In the frame of link k (spatial vectors [omega; v], S_k the
joint axis, X the joint transforms):

- Mass matrix (composite-rigid-body algorithm, Featherstone, RBDA section 6.2):
  I^C_k = I_k + X_{k+1}^T I^C_{k+1} X_{k+1}, and M_jk = S_j . (X_{k<-j}^T I^C_k S_k)
  for j <= k; M is symmetric, the other half is mirrored.
- Coriolis matrix. The recursion's body force is I a + B(v) u with
  B(v) u = 1/2 [v x* (I u) + u x* (I v) - I (v x u)]. Column j of C (u = e_j) puts
  u_i = S_j and a_i = S_dot_j = v_j x S_j (carried to link i) on every link i >= j, so

      C_jk = S_j . (I^C_m S_dot_k + B^C_m S_k),  m = max(j, k),  expressed in frame m,

  with composites summed like I^C. B splits into a symmetric part 1/2 D and an
  antisymmetric part 1/2 (u x* h): D(v, I) = v x* I - I v x is the rate of change of
  I (a rigid-body inertia with zero mass: 9 numbers), and h = I v the momentum, so
  B^C_m u = 1/2 D^C_m u + 1/2 u x* h^C_m where h^C is carried back as a force. Hence

      C_jk (j <= k) = S_j . F_k^(j),
      C_kj (j <  k) = S_j^(k) . Bt_k + S_dot_j^(k) . A_k,
      F_k  = I^C_k S_dot_k + 1/2 D^C_k S_k + 1/2 S_k x* h^C_k,
      Bt_k = 1/2 D^C_k S_k - 1/2 S_k x* h^C_k,   A_k = I^C_k S_k,

  where F_k^(j) is F_k carried back to frame j (as a force) and S_j^(k), S_dot_j^(k)
  are S_j, S_dot_j carried out to frame k (as motions). This is the
  Christoffel C: the body force is Christoffel-consistent (docs/controllers.md, tested
  against SymPy's Christoffel symbols), and C + C^T = M_dot holds by construction
  (the symmetric parts are 1/2 D^C, the rates of I^C).

Inertias are kept as their 10 numbers (m, h = m c, I about the origin) and moved
between frames by the parallel-axis rule, not as 6 x 6 congruences X^T I X: the 6 x 6
product recomputes the repeated and the zero entries of the rigid-body pattern, which
CasADi cannot see cancel.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
import sympy as sp

from ..symbolic.frames import JointFrame
from .recursion import JointTransform, crf, crm, joint_transforms_sx


def _symmetric(entries: dict[tuple[int, int], ca.SX]) -> ca.SX:
    """3 x 3 symmetric SX matrix from its lower-triangle entries (r >= c)."""
    out = ca.SX.zeros(3, 3)
    for r in range(3):
        for c in range(3):
            out[r, c] = entries[(max(r, c), min(r, c))]
    return out


class RigidInertia:
    """Spatial inertia [[Ibar, h x], [(h x)^T, m 1]] about a frame's origin, by its
    numbers: m, h (first moment, m c), Ibar (3 x 3, about the origin). m = 0 also holds
    the rate D(v, I) of an inertia, whose pattern is the same."""

    def __init__(self, m: ca.SX, h: ca.SX, Ibar: ca.SX):
        self.m, self.h, self.Ibar = m, h, Ibar

    @staticmethod
    def of(I6: np.ndarray | ca.SX) -> RigidInertia:
        """From a 6 x 6 spatial inertia (newton_euler.spatial_inertia's layout)."""
        if not isinstance(I6, ca.SX):
            I6 = np.asarray(I6, dtype=float)
            h = np.array([I6[2, 4], I6[0, 5], I6[1, 3]])
            H = np.array([[0, -h[2], h[1]], [h[2], 0, -h[0]], [-h[1], h[0], 0]])
            pattern = np.block([[I6[:3, :3], H], [H.T, I6[3, 3] * np.eye(3)]])
            if not np.array_equal(I6, pattern) or not np.array_equal(I6[:3, :3],
                                                                     I6[:3, :3].T):
                raise ValueError("not a spatial inertia: the 6 x 6 pattern does not hold")
            I6 = ca.SX(ca.DM(I6))
        return RigidInertia(I6[3, 3], ca.vertcat(I6[2, 4], I6[0, 5], I6[1, 3]), I6[:3, :3])

    def __add__(self, other: RigidInertia) -> RigidInertia:
        return RigidInertia(self.m + other.m, self.h + other.h, self.Ibar + other.Ibar)

    def times(self, u: ca.SX) -> ca.SX:
        """I u = [Ibar w + h x v; m v - h x w]."""
        w, v = u[:3], u[3:]
        return ca.vertcat(ca.mtimes(self.Ibar, w) + ca.cross(self.h, v),
                          self.m * v - ca.cross(self.h, w))

    def rate(self, u: ca.SX) -> RigidInertia:
        """D(u, I) = u x* I - I u x for a body moving with u = [w; v]: mass rate 0,
        first-moment rate w x h + m v, and Ibar rate
        [w x] Ibar - Ibar [w x] - (h v^T + v h^T) + 2 (v . h) 1."""
        w, v = u[:3], u[3:]
        W = ca.horzcat(*[ca.cross(w, self.Ibar[:, c]) for c in range(3)])  # [w x] Ibar
        vh = ca.dot(v, self.h)
        J = {(r, c): W[r, c] + W[c, r] - (self.h[r] * v[c] + v[r] * self.h[c])
             + (2 * vh if r == c else 0) for r in range(3) for c in range(r + 1)}
        return RigidInertia(ca.SX(0), ca.cross(w, self.h) + self.m * v, _symmetric(J))

    def in_parent(self, R: ca.SX, p: ca.SX, about_z: bool) -> RigidInertia:
        """The same inertia about the origin of a frame in which this one's frame has
        pose (R, p), i.e. X^T I X (parallel-axis rule):
        h' = R h + m p,  Ibar' = R Ibar R^T - (c p^T + p c^T) + 2 (p . c) 1
        + m (|p|^2 1 - p p^T), c = R h. ``about_z``: R is a rotation about z by an
        angle with cos, sin = R[0, 0], R[1, 0]; its R Ibar R^T in double angles:
        with d = Ixx - Iyy, Ixx' = Ixx - d sin^2 q - Ixy sin 2q, Iyy' = Iyy + d sin^2 q +
        Ixy sin 2q, Ixy' = Ixy cos 2q + d sin q cos q (4 products)."""
        c = ca.mtimes(R, self.h)
        I = self.Ibar
        if about_z:
            co, si = R[0, 0], R[1, 0]
            sc, ss = si * co, si * si
            s2, c2 = 2 * sc, 1 - 2 * ss  # sin 2q, cos 2q
            d = I[0, 0] - I[1, 1]
            d_ss, xy_s2 = d * ss, I[1, 0] * s2
            rot = {(0, 0): I[0, 0] - d_ss - xy_s2,
                   (1, 1): I[1, 1] + d_ss + xy_s2,
                   (1, 0): I[1, 0] * c2 + d * sc,
                   (2, 0): co * I[2, 0] - si * I[2, 1],
                   (2, 1): si * I[2, 0] + co * I[2, 1],
                   (2, 2): I[2, 2]}
        else:
            RIR = ca.mtimes([R, I, R.T])
            rot = {(r, k): RIR[r, k] for r in range(3) for k in range(r + 1)}
        pc, pp = ca.dot(p, c), ca.dot(p, p)
        out = {(r, k): rot[(r, k)] - (c[r] * p[k] + p[r] * c[k])
               + self.m * ((pp if r == k else 0) - p[r] * p[k]) + (2 * pc if r == k else 0)
               for r in range(3) for k in range(r + 1)}
        return RigidInertia(self.m, c + self.m * p, _symmetric(out))

    def back(self, X: JointTransform) -> RigidInertia:
        """X^T I X: from frame i to frame i-1, one factor of X at a time."""
        I = self
        for R, p, about_z in reversed(X.poses):
            I = I.in_parent(R, p, about_z)
        return I


def _composites(inertias: Sequence[RigidInertia], Xs: Sequence[JointTransform]
                ) -> list[RigidInertia]:
    """I^C_k = I_k + X_{k+1}^T I^C_{k+1} X_{k+1}, from the tip in."""
    n = len(inertias)
    out: list[RigidInertia] = [None] * n  # type: ignore[list-item]
    for k in reversed(range(n)):
        out[k] = inertias[k] if k == n - 1 else inertias[k] + out[k + 1].back(Xs[k + 1])
    return out


def _inertias(inertias: Sequence[np.ndarray | ca.SX]) -> list[RigidInertia]:
    return [RigidInertia.of(I) for I in inertias]


def mass_matrix_crba(frames: Sequence[JointFrame], inertias: Sequence[np.ndarray | ca.SX],
                     q: ca.SX, q_symbols: sp.Matrix, trig: dict | None = None,
                     transforms: tuple | None = None) -> ca.SX:
    """M(q) by the composite-rigid-body algorithm (module docstring); ``transforms`` as
    in recursion_sx."""
    n = len(frames)
    Xs, Ss = transforms or joint_transforms_sx(frames, q, q_symbols, trig)
    IC = _composites(_inertias(inertias), Xs)
    M = ca.SX.zeros(n, n)
    for k in range(n):
        F = IC[k].times(Ss[k])
        M[k, k] = ca.dot(Ss[k], F)
        for j in reversed(range(k)):
            F = Xs[j + 1].force_back(F)
            M[j, k] = M[k, j] = ca.dot(Ss[j], F)
    return M


def coriolis_composite(frames: Sequence[JointFrame], inertias: Sequence[np.ndarray | ca.SX],
                       q: ca.SX, q_dot: ca.SX, q_symbols: sp.Matrix,
                       trig: dict | None = None) -> ca.SX:
    """C(q, q_dot), Christoffel, from composite inertias, their rates and the composite
    momenta (module docstring)."""
    n = len(frames)
    Xs, Ss = joint_transforms_sx(frames, q, q_symbols, trig)
    bodies = _inertias(inertias)
    # rates and momenta are linear in I: taken of I/2 (constants), the 1/2 of B costs
    # no products
    halves = _inertias([0.5 * (I if isinstance(I, ca.SX) else np.asarray(I, dtype=float))
                        for I in inertias])
    v_prev = ca.SX.zeros(6, 1)
    S_dot, half_rates, half_momenta = [], [], []
    for k in range(n):
        carried = Xs[k].motion(v_prev)
        v_k = carried + Ss[k] * q_dot[k]
        # d/dt of the axis S_k fixed in link k: v_k x S_k = (X v_{k-1}) x S_k, since
        # S_k x S_k = 0 (which CasADi cannot see: a x b - b x a of other nodes)
        S_dot.append(ca.mtimes(crm(carried), Ss[k]))
        half_rates.append(halves[k].rate(v_k))
        half_momenta.append(halves[k].times(v_k))
        v_prev = v_k
    IC, half_DC = _composites(bodies, Xs), _composites(half_rates, Xs)
    half_hC = list(half_momenta)
    for k in reversed(range(n - 1)):
        half_hC[k] = half_momenta[k] + Xs[k + 1].force_back(half_hC[k + 1])
    C = ca.SX.zeros(n, n)
    F, Bt, A = [], [], []
    for k in range(n):
        half_D, half_h = half_DC[k].times(Ss[k]), ca.mtimes(crf(Ss[k]), half_hC[k])
        I_S_dot = IC[k].times(S_dot[k])
        F.append(I_S_dot + half_D + half_h)
        Bt.append(half_D - half_h)
        A.append(IC[k].times(Ss[k]))
        C[k, k] = ca.dot(Ss[k], I_S_dot + half_D)  # S . (S x* h) = 0
    # above the diagonal F_k is carried back to frame j, below S_j and S_dot_j are
    # carried out to frame k: the same sums, fewest instructions (ops and register
    # pressure measured both ways by bench/kernels.py on the PUMA)
    for k in range(n):
        f = F[k]
        for j in reversed(range(k)):
            f = Xs[j + 1].force_back(f)
            C[j, k] = ca.dot(Ss[j], f)
    for j in range(n):
        s, s_dot = Ss[j], S_dot[j]
        for k in range(j + 1, n):
            s, s_dot = Xs[k].motion(s), Xs[k].motion(s_dot)
            C[k, j] = ca.dot(s, Bt[k]) + ca.dot(s_dot, A[k])
    return C
