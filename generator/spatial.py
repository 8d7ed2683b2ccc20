"""Spatial vector algebra and the Slotine-Li Newton-Euler recursion, written once for
any scalar: SymPy or SymEngine (the symbolic model, stage 2), CasADi SX (the kernels,
stage 3) or numpy floats.

Conventions (Featherstone): motion vectors [omega; v], force vectors [n; f], in link
coordinates; X_i maps frame i-1 motion to frame i; S_i is joint i's motion subspace.

The only scalar-specific parts are a handful of constructors, given by an
:class:`Algebra` (``SYMPY`` and ``NUMPY`` here, ``engine.SYMENGINE``,
``recursion.SX``); every formula below is shared, so the SymPy truth and the CasADi
kernels cannot drift apart.

The recursion (docs/controllers.md, "Dynamics"), with reference velocities v = q_dot_r
and accelerations w = q_ddot_r:

    v_i = X_i v_{i-1} + S_i q_dot_i          (link velocity)
    u_i = X_i u_{i-1} + S_i v_i              (link reference velocity)
    a_i = X_i a_{i-1} + S_i w_i + v_i x S_i v_i   (world-frame J_dot: S_i moves with v_i)
    f_i = I_i a_i + B(v_i) u_i,  B(v) u = 1/2 [v x* (I u) + u x* (I v) - I (v x u)]
    tau_i = S_i^T (f_i + X_{i+1}^T F_{i+1})

This body factorisation (Echeandia & Wensing 2021) makes C the Christoffel C, so
M_dot - 2C is skew; with u = v it is the usual v x* I v.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import sympy as sp

from .floats import matmul


class Algebra:
    """The constructors that differ between scalar types."""

    half: Any = 0.5

    def matrix(self, rows: list[list[Any]]) -> Any:
        raise NotImplementedError

    def zeros(self, rows: int, cols: int) -> Any:
        raise NotImplementedError

    def eye(self, size: int) -> Any:
        raise NotImplementedError

    def blocks(self, a: Any, b: Any, c: Any, d: Any) -> Any:
        """[[a, b], [c, d]] as one explicit matrix."""
        raise NotImplementedError

    def mul(self, a: Any, b: Any) -> Any:
        raise NotImplementedError

    def T(self, a: Any) -> Any:
        return a.T


class SympyAlgebra(Algebra):
    half = sp.Rational(1, 2)

    def matrix(self, rows):
        return sp.Matrix(rows)

    def zeros(self, rows, cols):
        return sp.zeros(rows, cols)

    def eye(self, size):
        return sp.eye(size)

    def blocks(self, a, b, c, d):
        # explicit: BlockMatrix.as_explicit is far slower
        return sp.Matrix.vstack(sp.Matrix.hstack(a, b), sp.Matrix.hstack(c, d))

    def mul(self, a, b):
        return a * b


SYMPY = SympyAlgebra()


class NumpyAlgebra(Algebra):
    """Plain float arrays (numeric inertias). Products are correctly rounded sums
    (``floats.matmul``), not BLAS: the same bits on every machine."""

    def matrix(self, rows):
        return np.array(rows, dtype=float)

    def zeros(self, rows, cols):
        return np.zeros((rows, cols))

    def eye(self, size):
        return np.eye(size)

    def blocks(self, a, b, c, d):
        return np.block([[a, b], [c, d]])

    def mul(self, a, b):
        return matmul(a, b)


NUMPY = NumpyAlgebra()


def skew(alg: Algebra, p) -> Any:
    """[p]x: skew(p) y = p x y."""
    return alg.matrix([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])


def crm(alg: Algebra, m) -> Any:
    """Spatial motion cross product: crm(m) y = m x y."""
    w, v = skew(alg, m[:3]), skew(alg, m[3:])
    return alg.blocks(w, alg.zeros(3, 3), v, w)


def crf(alg: Algebra, m) -> Any:
    """Spatial force cross product: crf(m) f = m x* f = -crm(m)^T f."""
    return -alg.T(crm(alg, m))


def plucker(alg: Algebra, R, p) -> Any:
    """Motion transform X_{B<-A} from B's pose (R, p) expressed in A."""
    Rt = alg.T(R)
    return alg.blocks(Rt, alg.zeros(3, 3), -alg.mul(Rt, skew(alg, p)), Rt)


def spatial_inertia(alg: Algebra, pi: Sequence[Any]) -> Any:
    """6 x 6 spatial inertia about the frame origin from the 10 standard parameters
    [m, hx, hy, hz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz] (h = m c, I about the origin)."""
    m, hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = pi
    I_o = alg.matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    H = skew(alg, [hx, hy, hz])
    return alg.blocks(I_o, H, alg.T(H), m * alg.eye(3))


def body_force(alg: Algebra, I, a, v, u=None) -> Any:
    """f = I a + B(v) u with the Christoffel-consistent B (module docstring); u None: u = v,
    f = I a + v x* I v."""
    Iv = alg.mul(I, v)
    if u is None:
        return alg.mul(I, a) + alg.mul(crf(alg, v), Iv)
    Iu = alg.mul(I, u)
    return (alg.mul(I, a) + alg.half * (alg.mul(crf(alg, v), Iu) + alg.mul(crf(alg, u), Iv))
            - alg.half * alg.mul(I, alg.mul(crm(alg, v), u)))


def forward_pass(alg: Algebra, transforms: Sequence, Ss: Sequence, q_dot, v, w, a0
                 ) -> Iterator[tuple[int, Any, Any, Any]]:
    """(i, a_i, v_i, u_i) outward from the base (module docstring); ``v`` None: u = v =
    q_dot, the standard recursion; ``a0`` = [0; -g]: the base accelerates against gravity."""
    v_prev = u_prev = alg.zeros(6, 1)
    a_prev = a0
    for i, (X, S) in enumerate(zip(transforms, Ss, strict=True)):
        v_i = X.motion(v_prev) + S * q_dot[i]
        if v is None:
            u_i = v_i
            a_i = X.motion(a_prev) + S * w[i] + alg.mul(crm(alg, v_i), S * q_dot[i])
        else:
            u_i = X.motion(u_prev) + S * v[i]
            a_i = X.motion(a_prev) + S * w[i] + alg.mul(crm(alg, v_i), S * v[i])
        yield i, a_i, v_i, u_i
        v_prev, u_prev, a_prev = v_i, u_i, a_i


def backward_pass(transforms: Sequence, forces: Sequence,
                  add: Callable[[int, Any, Any], Any]) -> Iterator[tuple[int, Any]]:
    """(i, F_i) inward from the tip, F_i = add(i, f_i, X_{i+1}^T F_{i+1}) (None at the
    tip): the force joint i carries, in frame i; tau_i = S_i^T F_i."""
    F = None
    for i in reversed(range(len(forces))):
        carried = transforms[i + 1].force_back(F) if F is not None else None
        F = add(i, forces[i], carried)
        yield i, F
