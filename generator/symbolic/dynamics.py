"""Rigid-body dynamics of the spec'd arm: standard parameters, M, C, G, F, energy.

docs/controllers.md, "Notation": M(q) q_ddot + C(q, q_dot) q_dot + G(q) = tau, C from
Christoffel symbols. All of M, C, G come from one recursive Newton-Euler pass in the
Slotine-Li form (``newton_euler``): tau(q, q_dot, v, w) = M w + C v + G, so
M = d tau / d w, C = d tau / d v and G = tau(q, 0, 0, 0): the derivatives are exact
because tau is linear in v and w.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..floats import dot
from ..spatial import SYMPY
from ..spec import RobotSpec
from .engine import SYMENGINE, LazyMatrix, ToSympy, to_engine
from .frames import exact
from .friction import coulomb_shape
from .kinematics import Kinematics
from .newton_euler import (
    PARAM_NAMES,
    joint_transforms,
    numeric_force,
    regressor_force,
    slotine_li_recursion,
    spatial_inertia,
)
from .truth import Truth, true_values


def standard_symbols(n: int) -> list[list[sp.Symbol]]:
    """Symbols m_j, hx_j, ..., Izz_j for j = 1..n (about the link frame origin)."""
    return [[sp.Symbol(f"{name}_{j}", real=True) for name in PARAM_NAMES]
            for j in range(1, n + 1)]


@dataclass(frozen=True)
class PlantRecursion:
    """What a numeric recursion needs: the true frames, spatial inertias, gravity, and
    the spatial inertia of 1 kg at the payload point (for a plant with another payload)."""

    frames: tuple
    inertias: tuple  # 6 x 6 numpy arrays about each link frame's origin
    gravity: np.ndarray
    payload_unit: np.ndarray | None = None  # 6 x 6, last link frame
    payload_mass: float = 0.0  # the spec's payload, already inside inertias[-1]


@dataclass(frozen=True)
class PayloadTerms:
    """The dynamics of 1 kg at the payload point, from its point Jacobian J_p (3 x n):
    M_u = J_p^T J_p, C_u = J_p^T J_p_dot (Christoffel-consistent for a point mass),
    G_u = -J_p^T g. A plant with payload m adds (m - spec mass) times these."""

    M: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix


def payload_terms(spec: RobotSpec, kin: Kinematics, true_lengths: dict) -> PayloadTerms | None:
    if spec.payload is None:
        return None
    pose = kin.link_poses[-1].xreplace(true_lengths)
    c = sp.Matrix([sp.Float(x) for x in spec.payload.position])
    p = pose[:3, :3] * c + pose[:3, 3]
    J_p = p.jacobian(kin.q)
    J_p_dot = sp.zeros(*J_p.shape)
    for j in range(spec.n):
        J_p_dot += J_p.diff(kin.q[j]) * kin.q_dot[j]
    return PayloadTerms(M=J_p.T * J_p, C=J_p.T * J_p_dot, G=-J_p.T * gravity_vector(spec))


def _term(name: str, doc: str) -> property:
    """A Dynamics term kept in ``terms`` (SymEngine), read as SymPy."""
    return property(lambda self: self.terms[name].sympy(), doc=doc)


@dataclass(frozen=True)
class Dynamics:
    q_dot_r: sp.Matrix  # n x 1 reference velocity (v in the regressor)
    q_ddot_r: sp.Matrix  # n x 1 reference acceleration (w)
    Y_full: sp.Matrix  # n x 10n regressor of the standard parameters (lengths symbolic)
    # "M", "C", "tau", "tau_id": LazyMatrix (SymEngine; SymPy when read, see the properties)
    terms: dict
    G: sp.Matrix
    F: sp.Matrix  # friction F(q_dot)
    q_ddot: sp.Matrix  # n x 1 joint accelerations
    potential: sp.Expr  # P(q), true parameters: G = dP/dq
    kinetic: sp.Expr  # T = 1/2 q_dot^T M q_dot
    plant: PlantRecursion | None = None  # the same dynamics for a numeric recursion
    payload: PayloadTerms | None = None  # per kg of payload (plant option)
    truth: Truth | None = None  # the true values the plant's terms are made of

    M = _term("M", "the mass matrix M(q), true parameters")
    C = _term("C", "the Coriolis matrix C(q, q_dot) (Christoffel), true parameters")
    tau = _term("tau", "M q_ddot_r + C q_dot_r + G (no friction), true parameters")
    tau_id = _term("tau_id", "M q_ddot + C q_dot + G (no friction), true parameters")


def gravity_vector(spec: RobotSpec) -> sp.Matrix:
    return sp.Matrix([exact(g) for g in spec.gravity])


def derive_dynamics(spec: RobotSpec, kin: Kinematics, engine: bool = True) -> Dynamics:
    """Regressor of the standard parameters and the true M, C, G, F, energy.

    ``engine``: run the Newton-Euler recursions in SymEngine (``engine.py``: the same
    formulas, about 200 times faster on a 6-DOF arm); Y_full, G and T come back as
    SymPy, M, C, tau and tau_id when first read (``terms``). False runs them in SymPy,
    the reference the tests compare against."""
    n = spec.n
    q, q_dot = kin.q, kin.q_dot
    v = sp.Matrix(sp.symbols(f"q_dot_r1:{n + 1}", real=True))
    w = sp.Matrix(sp.symbols(f"q_ddot_r1:{n + 1}", real=True))
    q_ddot = sp.Matrix(sp.symbols(f"q_ddot1:{n + 1}", real=True))
    g = gravity_vector(spec)
    if engine:
        alg, into = SYMENGINE, to_engine
        back = ToSympy([*q, *q_dot, *v, *w, *q_ddot, *kin.a_k])
    else:
        alg, into, back = SYMPY, (lambda m: m), None

    def transforms_in(frames):
        Xs, Ss = joint_transforms(frames, q)
        return [into(X) for X in Xs], [into(S) for S in Ss]

    q_dot_in, v_in, w_in = into(q_dot), into(v), into(w)
    Y_full = slotine_li_recursion(
        kin.frames, q, q_dot_in, v_in, w_in, into(g),
        lambda i, a, vel, u: regressor_force(a, vel, u, alg), transforms_in(kin.frames), alg)

    # The plant's true dynamics: the same recursion with numeric inertias, and the
    # uncertain lengths at their true values (the plant knows its own arm).
    truth = true_values(spec, kin)
    true_lengths = truth.exact_lengths
    frames_true = [type(f)(f.pre.xreplace(true_lengths), f.revolute, f.axis, f.offset,
                           f.post.xreplace(true_lengths)) for f in kin.frames]
    params = truth.standard
    inertias = [spatial_inertia([sp.Float(float(p)) for p in params[i]]) for i in range(n)]
    inertias_in = [into(I) for I in inertias]
    transforms = transforms_in(frames_true)

    def recursion(qd, vr, wr, gr):
        rows = slotine_li_recursion(frames_true, q, qd, vr, wr, gr,
                                    lambda i, a, vel, u: numeric_force(inertias_in[i], a, vel,
                                                                       u, alg),
                                    transforms, alg)
        # one column per link's contribution; the torque is their sum
        return [sum(rows[i, j] for j in range(n)) for i in range(n)]

    # tau is linear in (v, w, g): feeding unit vectors into the recursion gives the
    # columns of M and C and the vector G directly, each simplified as it is built,
    # instead of differentiating one large summed tree (64 s -> 3 s on the PUMA).
    zero_n, zero_g = alg.zeros(n, 1), alg.zeros(3, 1)
    unit = [alg.eye(n)[:, k] for k in range(n)]
    columns = {"M": [recursion(zero_n, zero_n, e, zero_g) for e in unit],
               "C": [recursion(q_dot_in, e, zero_n, zero_g) for e in unit]}
    M = alg.matrix([[col[i] for col in columns["M"]] for i in range(n)])
    C = alg.matrix([[col[i] for col in columns["C"]] for i in range(n)])
    G = alg.matrix([[x] for x in recursion(zero_n, zero_n, zero_n, into(g))])
    # tau and the standard inverse dynamics (v = q_dot, w = q_ddot) from the columns: the
    # same linear combination the recursion would build, without running it again with
    # every input symbolic (the two costliest of its 15 runs on the PUMA)
    tau = alg.mul(M, w_in) + alg.mul(C, v_in) + G
    tau_id = alg.mul(M, into(q_ddot)) + alg.mul(C, q_dot_in) + G
    kinetic = alg.mul(alg.mul(alg.T(q_dot_in), M), q_dot_in)[0, 0] / 2
    terms = {"M": LazyMatrix(M, back), "C": LazyMatrix(C, back),
             "tau": LazyMatrix(tau, back), "tau_id": LazyMatrix(tau_id, back)}
    if back is not None:
        Y_full, G = (back.matrix(x) for x in (Y_full, G))
        kinetic = back(kinetic)

    # friction.py's F_i; the offset only where the spec has one (its expression, and so
    # every package without, stays as it was)
    F = sp.Matrix([sp.Float(link.viscous) * q_dot[i] + sp.Float(link.coulomb)
                   * coulomb_shape(q_dot[i], link.coulomb_width)
                   + (sp.Float(link.torque_offset) if link.torque_offset else 0)
                   for i, link in enumerate(spec.links)])

    # P(q) = -g^T sum_j (m_j p_j + R_j h_j): the work gravity does on every link's COM
    potential = sp.Integer(0)
    for j, pose in enumerate(kin.link_poses):
        pose = pose.xreplace(true_lengths)
        m_j = sp.Float(float(params[j, 0]))
        h_j = sp.Matrix([sp.Float(float(x)) for x in params[j, 1:4]])
        potential -= (g.T * (m_j * pose[:3, 3] + pose[:3, :3] * h_j))[0, 0]
    unit = None
    if spec.payload is not None:
        c = np.array(spec.payload.position, dtype=float)
        I_o = dot(c, c) * np.eye(3) - np.outer(c, c)
        unit = np.array(spatial_inertia([sp.Float(x) for x in (
            1.0, *c, I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2])]),
            dtype=float)
    plant = PlantRecursion(frames=tuple(frames_true),
                           inertias=tuple(np.array(I, dtype=float) for I in inertias),
                           gravity=np.array([float(x) for x in g]), payload_unit=unit,
                           payload_mass=spec.payload.mass if spec.payload else 0.0)
    return Dynamics(q_dot_r=v, q_ddot_r=w, Y_full=Y_full, terms=terms, G=G, F=F,
                    q_ddot=q_ddot,
                    potential=potential, kinetic=kinetic, plant=plant,
                    payload=payload_terms(spec, kin, true_lengths), truth=truth)
