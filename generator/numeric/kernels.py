"""The kernel set: every numeric function the controllers, plant and tests need.

Each kernel is a named SymPy expression with named inputs; ``casadi_functions``
turns them into ``casadi.Function`` objects (``<robot>_<kernel>``), which are what
code generation prints and what tests evaluate. The list is the one place that says
which kernels exist, with which arguments, in which order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import sympy as sp

from ..robot_model import RobotModel
from ..symbolic.engine import LazyMatrix, matmul, substitute
from ..symbolic.kinematics import rotation_matrix, rotation_vector, skew
from . import rotation
from .casadi_bridge import SympyToCasadi, to_casadi_function
from .composite import coriolis_composite, mass_matrix_crba
from .recursion import recursion_sx


@dataclass(frozen=True)
class Kernel:
    name: str  # without the robot prefix
    doc: str
    inputs: tuple[tuple[str, sp.Matrix], ...]
    # SymPy (or engine.LazyMatrix, SymPy when read): the truth tests evaluate
    outputs: tuple[tuple[str, sp.Matrix | LazyMatrix], ...]
    # optional: build the CasADi outputs directly from the SX inputs (and the trig map
    # of the cs input) instead of translating ``outputs`` (same values, cheaper)
    build: Callable[[list[ca.SX], dict | None], list[ca.SX]] | None = None


def kernel_list(model: RobotModel) -> list[Kernel]:
    """Kernels of docs/controllers.md's notation, for the controller and for the plant."""
    kin, dyn = model.kin, model.dyn
    q, q_dot, v, a_k = kin.q, kin.q_dot, kin.v, kin.a_k
    q_dot_r, q_ddot_r = dyn.q_dot_r, dyn.q_ddot_r
    true_k = {s: sp.Float(float(val)) for s, val in zip(a_k, model.A_K, strict=True)}
    Y_d = model.Y_d
    a_d = sp.Matrix(sp.symbols(f"a_d1:{len(model.A_D) + 1}", real=True))
    q_ddot = dyn.q_ddot
    # symbol for symbol, in SymEngine (SymPy's subs tried to match every subexpression:
    # 60 % of the PUMA's codegen time once; its xreplace still took 10 s on a 7-chain)
    tau_id = substitute(Y_d, {**dict(zip(q_dot_r, q_dot, strict=True)),
                              **dict(zip(q_ddot_r, q_ddot, strict=True))})
    kernels = [
        Kernel("fk", "task coordinates x = f(q; a_k)", (("q", q), ("a_k", a_k)),
               (("x", kin.x),), build=_pose_fk(model, {})),
        Kernel("jacobian", "task Jacobian J(q; a_k)", (("q", q), ("a_k", a_k)),
               (("J", kin.J),)),
        Kernel("jacobian_dot", "time derivative J_dot(q, q_dot; a_k)",
               (("q", q), ("q_dot", q_dot), ("a_k", a_k)), (("J_dot", kin.J_dot),)),
        Kernel("jacobian_dot_v", "product J_dot(q, q_dot; a_k) v",
               (("q", q), ("q_dot", q_dot), ("a_k", a_k), ("v", v)),
               (("J_dot_v", matmul(kin.J_dot, v)),)),
        Kernel("regressor_k", "kinematic regressor: J v = Y_k(q, v) a_k + y_0(q, v)",
               (("q", q), ("v", v)), (("Y_k", kin.Y_k), ("y_0", kin.y_0))),
        Kernel("mass", "mass matrix M(q)", (("q", q),), (("M", dyn.terms["M"]),),
               build=_recursive_term(model, "M")),
        Kernel("coriolis", "Coriolis matrix C(q, q_dot) (Christoffel)",
               (("q", q), ("q_dot", q_dot)), (("C", dyn.terms["C"]),),
               build=_recursive_term(model, "C")),
        Kernel("gravity", "gravity torque G(q)", (("q", q),), (("G", dyn.G),),
               build=_recursive_term(model, "G")),
        Kernel("friction", "friction torque F(q_dot)", (("q_dot", q_dot),), (("F", dyn.F),)),
        Kernel("regressor_d", "Slotine-Li regressor: Y_d a_d = M w + C v + G + F(v)",
               (("q", q), ("q_dot", q_dot), ("q_dot_r", q_dot_r), ("q_ddot_r", q_ddot_r)),
               (("Y_d", Y_d),)),
        Kernel("regressor_id", "inverse-dynamics regressor H(q, q_dot, q_ddot) = Y_d(q, "
               "q_dot, q_dot, q_ddot)", (("q", q), ("q_dot", q_dot), ("q_ddot", q_ddot)),
               (("H", tau_id),)),
        Kernel("regressor_d_a", "product Y_d(q, q_dot, q_dot_r, q_ddot_r) a_d",
               (("q", q), ("q_dot", q_dot), ("q_dot_r", q_dot_r), ("q_ddot_r", q_ddot_r),
                ("a_d", a_d)), (("tau", matmul(Y_d, a_d)),)),
        Kernel("inverse_dynamics", "true tau = M w + C v + G + F(v) (recursive, plant "
               "parameters)", (("q", q), ("q_dot", q_dot), ("q_dot_r", q_dot_r),
                               ("q_ddot_r", q_ddot_r)),
               (("tau", dyn.terms["tau"].plus(
                   dyn.F.xreplace(dict(zip(q_dot, q_dot_r, strict=True))))),),
               build=_recursive(model, slotine_li=True)),
        Kernel("inverse_dynamics_std", "true tau = M q_ddot + C q_dot + G + F (standard "
               "recursive Newton-Euler, v = q_dot)", (("q", q), ("q_dot", q_dot),
                                                      ("q_ddot", q_ddot)),
               (("tau", dyn.terms["tau_id"].plus(dyn.F)),),
               build=_recursive(model, slotine_li=False)),
        Kernel("fk_true", "task coordinates with the plant's true a_k", (("q", q),),
               (("x", substitute(kin.x, true_k)),), build=_pose_fk(model, true_k)),
        Kernel("energy", "kinetic and potential energy of the plant",
               (("q", q), ("q_dot", q_dot)),
               (("T", sp.Matrix([dyn.kinetic])), ("P", sp.Matrix([dyn.potential]))),
               build=_energy(model)),
    ]
    if model.spec.orientation:
        kernels.append(_task_error_kernel(model.spec.m))
    # every kernel of q also takes cs = [cos q; sin q]: computed once per control step by
    # the caller, so no kernel calls libm trig (and the C28x's TMU does it once)
    cs = sp.Matrix(sp.symbols(f"cos_q1:{kin.q.shape[0] + 1}", real=True)
                   + sp.symbols(f"sin_q1:{kin.q.shape[0] + 1}", real=True))
    out = []
    for k in kernels:
        names = [n for n, _ in k.inputs]
        if "q" in names:
            i = names.index("q") + 1
            k = Kernel(k.name, k.doc, k.inputs[:i] + (("cs", cs),) + k.inputs[i:], k.outputs,
                       k.build)
        out.append(k)
    return out


def _pose_fk(model: RobotModel, values: dict):
    """SX builder of x = [p; log R] for a pose task (None otherwise): the position rows and
    R are translated from SymPy, log R is numeric.rotation's branching one. ``values``
    fixes a_k (the plant's truth for fk_true)."""
    kin = model.kin
    if kin.R is None:
        return None
    p = kin.x.shape[0] - 3
    position, R = kin.x[:p, :].xreplace(values), kin.R.xreplace(values)
    free = [s for s in kin.a_k if s not in values]

    def build(args: list[ca.SX], trig: dict | None) -> list[ca.SX]:
        symbols = {s: args[0][i] for i, s in enumerate(kin.q)}
        symbols.update({s: args[2][i] for i, s in enumerate(free)})
        tr = SympyToCasadi(symbols, trig)
        return [ca.vertcat(tr.matrix(position), rotation.rotation_vector(tr.matrix(R)))]
    return build


def _task_error_kernel(m: int) -> Kernel:
    """(Delta x, d/dt Delta x) of a pose task (docs/controllers.md eqs. P1, P2); the SymPy
    outputs are the textbook formulas (exact away from theta = 0 and pi), the C the
    branching ones of numeric.rotation."""
    x, x_dot, x_d, x_dot_d = (sp.Matrix(sp.symbols(f"{name}1:{m + 1}", real=True))
                              for name in ("x", "x_dot", "x_d", "x_dot_d"))
    p = m - 3
    E = rotation_matrix(x[p:, :]) * rotation_matrix(x_d[p:, :]).T
    e = rotation_vector(E)
    w_e = x_dot[p:, :] - E * x_dot_d[p:, :]
    t = sp.sqrt(e.dot(e))
    K = skew(e)
    J_l_inv = sp.eye(3) - K / 2 + (1 / t**2 - (1 + sp.cos(t)) / (2 * t * sp.sin(t))) * K * K
    dx = (x[:p, :] - x_d[:p, :]).col_join(e)
    dx_dot = (x_dot[:p, :] - x_dot_d[:p, :]).col_join(J_l_inv * w_e)
    return Kernel("task_error", "pose error: Delta x = [p - p_d; log(R R_d^T)] and its time "
                  "derivative", (("x", x), ("x_dot", x_dot), ("x_d", x_d), ("x_dot_d", x_dot_d)),
                  (("dx", dx), ("dx_dot", dx_dot)),
                  build=lambda args, _trig: list(rotation.task_error(*args)))


def _recursive(model: RobotModel, slotine_li: bool):
    """SX builder of tau + F by the numeric recursion (generator.numeric.recursion): F(v)
    in the Slotine-Li form, F(q_dot) in the standard one."""
    plant, dyn, q_sym = model.dyn.plant, model.dyn, model.q
    friction = to_casadi_function("friction", (("q_dot", model.q_dot),), (("F", dyn.F),))

    def build(args: list[ca.SX], trig: dict | None) -> list[ca.SX]:
        if slotine_li:
            q, _cs, q_dot, v, w = args
        else:
            (q, _cs, q_dot, w), v = args, None
        tau = recursion_sx(plant.frames, plant.inertias, plant.gravity, q, q_dot, v, w, q_sym,
                           trig)
        # the Slotine-Li form takes the friction at v, as Y_d does (F(v); v = q_dot else)
        return [tau + friction(q_dot if v is None else v)]
    return build if plant is not None else None


def _recursive_term(model: RobotModel, term: str):
    """SX builder of M, C or G of the plant's numeric dynamics: M and C by the
    composite-rigid-body recursions of ``composite_sx`` (the same tau = M w + C v + G
    regrouped per link), G = tau(q, 0, 0, 0) of the Newton-Euler recursion."""
    plant, q_sym, n = model.dyn.plant, model.q, model.spec.n
    if plant is None:
        return None

    def build(args: list[ca.SX], trig: dict | None) -> list[ca.SX]:
        q, zero = args[0], ca.SX.zeros(n, 1)
        if term == "M":
            return [mass_matrix_crba(plant.frames, plant.inertias, q, q_sym, trig)]
        if term == "C":
            return [coriolis_composite(plant.frames, plant.inertias, q, args[2], q_sym, trig)]
        return [recursion_sx(plant.frames, plant.inertias, plant.gravity, q, zero, None, zero,
                             q_sym, trig)]
    return build


def _energy(model: RobotModel):
    """SX builder of T = 1/2 q_dot^T M q_dot (M by the composite-rigid-body recursion,
    as the mass kernel) and P (translated from SymPy: a short sum of link heights)."""
    plant, q_sym = model.dyn.plant, model.q
    if plant is None:
        return None

    def build(args: list[ca.SX], trig: dict | None) -> list[ca.SX]:
        q, _cs, q_dot = args
        M = mass_matrix_crba(plant.frames, plant.inertias, q, q_sym, trig)
        symbols = {s: q[i] for i, s in enumerate(q_sym)}
        P = SympyToCasadi(symbols, trig)(model.dyn.potential)
        return [0.5 * ca.mtimes(q_dot.T, ca.mtimes(M, q_dot)), P]
    return build


def casadi_functions(model: RobotModel, kernels: list[Kernel] | None = None,
                     tick=None) -> dict[str, ca.Function]:
    """``casadi.Function`` per kernel, named ``<robot>_<kernel>``.

    Pass ``kernels`` when the caller already holds ``kernel_list(model)``: building the
    list substitutes into the regressor, seconds of SymPy work on a 6-DOF arm.
    """
    prefix = model.spec.name
    out = {}
    for k in kernel_list(model) if kernels is None else kernels:
        out[k.name] = to_casadi_function(f"{prefix}_{k.name}", k.inputs, k.outputs, k.build)
        if tick:
            tick()
    return out
