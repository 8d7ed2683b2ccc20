"""The package's plant, twice: plant.py (numpy, printed from SymPy: the readable,
independent path) and plant_step.c/.h (the forward-dynamics and sensor kernels from
CasADi, and codegen's own Runge-Kutta stage loops and plant_advance over them)."""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from contract.integration import MAX_PERIOD, METHODS, Method, usable_methods
from contract.manifest import DEFAULT_SPEED, PLANT_FUNCTIONS

from ..numeric.kernels import Kernel
from ..numeric.plant_step import (
    COS_TAYLOR,
    INCREMENT_MAX,
    SIN_TAYLOR,
    SUBSTEPS,
    coulomb_jumps,
    plant_functions,
    stiff_max_step,
)
from ..robot_model import RobotModel
from .environment import template_env, version, work_sizes
from .numpy_printer import print_function
from .targets import C_DOUBLE, NUMPY

_PLANT_ARG = {"q_dot": "qd", "q_dot_r": "qd_r", "q_ddot_r": "qdd_r"}


def render_plant_py(model: RobotModel, kernels: dict[str, Kernel]) -> str:
    spec = model.spec
    funcs = []
    for pname, kname, idx, doc in PLANT_FUNCTIONS:
        k = kernels[kname]
        out = k.outputs[idx][1]
        # plant.py takes q alone and does its own trig: no cs argument
        inputs = [(_PLANT_ARG.get(n, n), s) for n, s in k.inputs if n != "cs"]
        if pname == "fk" and spec.orientation:
            # the template's fk joins these with its own log R (the SymPy formula of
            # log R has no branch for the angles near pi a tool pointing down sits at)
            funcs += [print_function("fk_position", "The position rows of x = f(q; a_k).",
                                     inputs, out[:spec.m - 3, :], defaults={"a_k": "A_K"},
                                     vector=True),
                      print_function("tool_rotation", "R(q), the tool frame's orientation "
                                     "(world <- last link).", inputs[:1], model.kin.R,
                                     vector=False)]
            continue
        # a_k last in every kernel signature, so it can default to the plant's truth
        funcs.append(print_function(pname, doc, inputs, out, defaults={"a_k": "A_K"},
                                    vector=out.shape[1] == 1 and kname != "regressor_d"
                                    and pname != "regressor_k"))
    pay = model.dyn.payload
    if pay is not None:
        qd_in = [("q", model.q), ("qd", model.q_dot)]
        funcs += [
            print_function("payload_mass_matrix", "M_u(q) of 1 kg at the payload point.",
                           [("q", model.q)], pay.M, vector=False),
            print_function("payload_coriolis", "C_u(q, qd) of 1 kg at the payload point.",
                           qd_in, pay.C, vector=False),
            print_function("payload_gravity", "G_u(q) of 1 kg at the payload point.",
                           [("q", model.q)], pay.G, vector=True)]
    lim = [lk.limits for lk in spec.links]
    return template_env().get_template(NUMPY.template).render(
        robot=spec.name, version=version(), spec_file=Path(spec.path).name, n=spec.n,
        m=spec.m, joint_names=[lk.joint_label for lk in spec.links], task_names=list(spec.task),
        a_d_names=list(model.base.names), a_k_names=list(spec.uncertain),
        a_d=[float(x) for x in model.A_D], a_k=[float(x) for x in model.A_K],
        position_limits=[list(x.position) if x.position else None for x in lim],
        velocity_limits=[x.velocity for x in lim], torque_limits=[x.torque for x in lim],
        functions=funcs, substeps=SUBSTEPS,
        methods=[{"order": m.order, "source": m.source,
                  "a": [[_fraction(a) for a in row] for row in m.A],
                  "b": [_fraction(b) for b in m.b]} for m in METHODS],
        has_payload=pay is not None,
        pose=spec.orientation, payload_mass=spec.payload.mass if spec.payload else 0.0)


def _fraction(value) -> str:
    """A rational as Python text that evaluates to its nearest double ("-3/16", "0")."""
    return str(value.numerator) if value.denominator == 1 else \
        f"{value.numerator}/{value.denominator}"


def _c_fraction(value) -> str:
    """A rational as a C double constant expression ("-3.0 / 16.0"): the compiler folds
    it to the nearest double, as Python's float(Fraction) does."""
    if value.denominator == 1:
        return f"{value.numerator}.0"
    return f"{value.numerator}.0 / {value.denominator}.0"


def _c_horner(coefficients, z: str) -> str:
    """plant_step.horner's evaluation order as C text."""
    text = f"({_c_fraction(coefficients[-1])})"
    for c in reversed(coefficients[:-1]):
        text = f"({_c_fraction(c)}) + {z} * ({text})"
    return text


def _method_entry(m: Method, prefix: str, work: dict) -> dict:
    return {"name": f"{prefix}_{m.part}", "work": work, "order": m.order,
            "stages": m.stages, "inputs": ["state", "tau", "h", "payload_delta"],
            "outputs": ["state_next"]}


# a joint's one-step Coulomb change of speed over this share of its speed limit (where
# the spec has none: 2 rad/s, 0.5 m/s): the explicit plant cannot hold it at rest
UNRESOLVED = 0.1


def _unresolved_coulomb(fd: ca.Function, spec, stiff: float | None) -> dict[str, float]:
    """The joints whose Coulomb friction the plant's longest explicit step (RK4's, or
    the stiff step) cannot resolve at rest, each with its one-step change of speed."""
    rk4 = next(m for m in METHODS if m.order == 4)
    h = rk4.max_step if stiff is None else min(rk4.max_step, stiff)
    jumps = coulomb_jumps(fd, spec.n, [lk.limits.position for lk in spec.links], h)
    out = {}
    for lk, jump in zip(spec.links, jumps, strict=True):
        speed = lk.limits.velocity or DEFAULT_SPEED[lk.joint]
        if lk.coulomb != 0 and lk.coulomb_width == 0 and jump > UNRESOLVED * speed:
            out[lk.joint_label] = round(jump, 6)
    return out


def render_plant_step(env, model: RobotModel, fns: dict
                ) -> tuple[str, str, dict, list[ca.Function]]:
    """plant_step.c/.h: the forward-dynamics and sensor kernels (CasADi) and the
    Runge-Kutta steps over them (templates/plant_step_rk.c.j2), the manifest's
    plant_step entry, and the forward-dynamics and sensor functions."""
    spec = model.spec
    prefix = f"{spec.name}_plant"
    fd, sensors = plant_functions(spec.name, model.dyn.plant, model.q, fns["friction"],
                                  fns["fk_true"], fns["jacobian"], list(model.A_K), spec.n)
    fd_work, sensors_work = work_sizes(fd), work_sizes(sensors)
    step_work = {"arg": 4, "res": 3, "iw": max(fd_work["iw"], sensors_work["iw"]),
                 "w": max(fd_work["w"], sensors_work["w"])}
    method_work = {"arg": 4, "res": 1, "iw": fd_work["iw"], "w": fd_work["w"]}
    advance_work = {**step_work, "res": 4}
    step_args = ("arg[0] state (2n): [q; q_dot], arg[1] tau (n): joint torques, arg[2] "
                 "{h} (1): s, arg[3] payload_delta (1): kg added to the spec's payload")
    docs = {fd.name(): (
        f"/* {fd.name()}: q_ddot = M(q)^-1 (tau - C(q, q_dot) q_dot - G(q) - F(q_dot))\n"
        " *   arg[0] q (n), arg[1] cs (2n): [cos q; sin q] (a prismatic joint's entries "
        "are unused),\n *   arg[2] q_dot (n), arg[3] tau (n), arg[4] payload_delta (1): "
        "kg\n *   res[0] q_ddot (n) */"),
        sensors.name(): (
        f"/* {sensors.name()}: the task-space readings of a state\n *   arg[0] state (2n)\n"
        " *   res[0] x (m), res[1] x_dot (m) */")}
    src, hdr = C_DOUBLE.emit([fd, sensors], "plant_step", prefix, docs)

    def weighted(coefficients) -> str:  # sum_j c_j k_j[r] in the stage order, zeros left out
        return " + ".join(f"({_c_fraction(c)}) * k[{j}][r]"
                          for j, c in enumerate(coefficients) if c != 0)

    # what the runner's rule reads of a package (contract.integration.usable_methods)
    # sign(q_dot) is discontinuous; a smooth Coulomb friction (coulomb_width) is not
    coulomb = any(lk.coulomb != 0 and lk.coulomb_width == 0 for lk in spec.links)
    stiff = stiff_max_step(fd, spec.n, [lk.limits.position for lk in spec.links])
    unresolved = _unresolved_coulomb(fd, spec, stiff) if coulomb else {}
    plant_rule = {"coulomb_friction": coulomb,
                  "parts": {m.part: {"order": m.order, "stages": m.stages} for m in METHODS}}
    methods = [{"part": m.part, "order": m.order, "stages": m.stages, "source": m.source,
                "stage_sums": [weighted(row) for row in m.A[1:]],
                "weight_sum": weighted(m.b)} for m in METHODS]
    ctx = dict(prefix=prefix, fd=fd.name(), sensors=sensors.name(), n=spec.n, methods=methods,
               revolute=[int(f.revolute) for f in model.dyn.plant.frames],
               increment_max=repr(INCREMENT_MAX), substeps=SUBSTEPS, coulomb=coulomb,
               usable=[{"order": m.order, "stages": m.stages, "part": m.part,
                        "max_step": repr(m.max_step if stiff is None
                                         else min(m.max_step, stiff))} for m in METHODS
                       if m.order in usable_methods(plant_rule)],
               max_period=repr(MAX_PERIOD),
               cos_series=_c_horner(COS_TAYLOR, "d2"), sin_series=_c_horner(SIN_TAYLOR, "d2"))
    functions = [{"name": f"{prefix}_{m.part}", **method_work,
                  "doc": (f"/* {prefix}_{m.part}: one step of h of {m.source} (order "
                          f"{m.order}, {m.stages} forward dynamics) under a constant "
                          f"torque\n *   {step_args.format(h='h')}\n *   res[0] "
                          "state_next (2n) */")} for m in METHODS]
    functions.append({"name": f"{prefix}_advance", **advance_work, "doc": (
        f"/* {prefix}_advance: the plant over one period ts under a constant torque, by the "
        "runner's rule\n *   (the method and steps with the fewest forward dynamics, each "
        "step within its\n *   method's longest; RK4 alone with Coulomb friction), then "
        f"the readings;\n *   returns 1 for ts outside [0, {MAX_PERIOD:g}] s\n *   "
        f"{step_args.format(h='ts')}\n *   res[0] state_next (2n), res[1] x (m), res[2] "
        "x_dot (m), res[3] (2): the order and\n *   the number of steps it took */")})
    functions.append({"name": f"{prefix}_step", **step_work, "doc": (
        f"/* {prefix}_step: the plant over one period, RK4 in {SUBSTEPS} substeps under a "
        f"constant torque\n *   {step_args.format(h='ts')}\n *   res[0] state_next (2n), "
        "res[1] x (m): task coordinates at state_next, res[2] x_dot (m) */")})
    closing = '#ifdef __cplusplus\n} /* extern "C" */\n#endif\n'
    body = env.get_template("plant_step_rk.c.j2").render(**ctx)
    decl = env.get_template("plant_step_rk.h.j2").render(functions=functions)
    if not src.rstrip().endswith(closing.rstrip()) or closing not in hdr:
        raise RuntimeError("CasADi's plant_step.c/.h no longer end as codegen expects")
    src = src[:src.rindex(closing)] + body + "\n" + closing
    at = hdr.rindex(closing)
    hdr = hdr[:at] + decl + closing + hdr[at + len(closing):]
    entry = {
        "name": f"{prefix}_step", "substeps": SUBSTEPS,
        "inputs": ["state", "tau", "ts", "payload_delta"],
        "outputs": ["state_next", "x", "x_dot"], "state": "[q; q_dot]",
        # sign(q_dot) is discontinuous: a high-order step buys nothing
        "coulomb_friction": coulomb,
        # s: the longest step the friction over the inertia allows (null: no limit)
        "stiff_max_step": stiff,
        # rad/s, by joint: where one step's Coulomb change of speed from rest is over
        # UNRESOLVED of the joint's speeds, the plant cannot hold it at rest
        "coulomb_unresolved": unresolved,
        "increment_max": INCREMENT_MAX, "work": step_work,
        "parts": {**{m.part: _method_entry(m, prefix, method_work) for m in METHODS},
                  "forward_dynamics": {"name": fd.name(), "work": fd_work,
                                       "inputs": ["q", "cs", "q_dot", "tau", "payload_delta"],
                                       "outputs": ["q_ddot"]},
                  "sensors": {"name": sensors.name(), "work": sensors_work,
                              "inputs": ["state"], "outputs": ["x", "x_dot"]},
                  "advance": {"name": f"{prefix}_advance", "work": advance_work,
                              "inputs": ["state", "tau", "ts", "payload_delta"],
                              "outputs": ["state_next", "x", "x_dot", "method"],
                              "max_period": MAX_PERIOD}}}
    return src, hdr, entry, [fd, sensors]
