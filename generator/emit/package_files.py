"""The generated package ``generated/<name>/``: rendering (pure) and atomic writing.

``render_package`` returns every file as bytes in memory; ``write_package`` moves a
complete temp dir into place, so a failed run leaves nothing half-written and an
existing package is replaced only by a complete new one; ``diff_package`` is what
``codegen --check`` reports.
"""

from __future__ import annotations

import json
from importlib import metadata, resources
from pathlib import Path

import casadi as ca
import jinja2
import symengine as se
import sympy as sp

from contract.atomic import OutputError, write_files
from contract.integration import MAX_PERIOD, METHODS, Method, usable_methods
from contract.manifest import (
    CASADI_FILE,
    LANES,
    LANES_FILE,
    MARKER,
    NO_BOUND_TEXT,
    PLANT_FUNCTIONS,
    SCHEMA_VERSION,
    controller_entry,
    protocol_entry,
)

from ..numeric.kernels import Kernel, casadi_functions, kernel_list
from ..numeric.plant_step import (
    COS_TAYLOR,
    INCREMENT_MAX,
    SIN_TAYLOR,
    SUBSTEPS,
    plant_functions,
)
from ..numeric.posed import ill_posed
from ..progress import SILENT, Progress
from ..robot_model import RobotModel
from . import casadi_file, controller, firmware, lanes
from .c import CODEGEN_OPTIONS, operation_counts_from_c
from .numpy_printer import print_function
from .targets import C_DOUBLE, C_FLOAT, C_TARGETS, NUMPY, c_targets

SPEC_COPY = "spec.yaml"
_PLANT_ARG = {"q_dot": "qd", "q_dot_r": "qd_r", "q_ddot_r": "qdd_r"}


def version() -> str:
    try:
        return metadata.version("manipgen")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0.1.0"


def _template(name: str) -> str:
    """A template's text from the installed package data (the top-level templates/ of
    a source tree is mapped to ``generator.templates`` in the wheel and in editable
    installs, see pyproject.toml)."""
    try:
        return resources.files("generator.templates").joinpath(name).read_text("utf-8")
    except (FileNotFoundError, ModuleNotFoundError):
        raise jinja2.TemplateNotFound(name) from None


def template_env() -> jinja2.Environment:
    # StrictUndefined: a missing variable is an error, never an empty string
    env = jinja2.Environment(loader=jinja2.FunctionLoader(_template),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                             autoescape=False)
    env.filters["pyrepr"] = repr  # Python literals (None, floats at full precision)
    env.filters["sz"] = lambda x: max(1, int(x))  # C has no zero-length arrays
    return env


def _plant(model: RobotModel, kernels: dict[str, Kernel]) -> str:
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


ARG_DOCS = {"q": "joint positions", "cs": "[cos q; sin q], computed once per step by the "
            "caller", "q_dot": "joint velocities", "q_dot_r": "reference joint velocities",
            "q_ddot_r": "reference joint accelerations", "v": "a joint-space vector",
            "w": "a joint-space acceleration", "a_k": "kinematic parameters (lengths, m)",
            "a_d": "base dynamic parameters", "tau": "joint torques"}


def kernel_comment(name: str, k: Kernel) -> str:
    """What a kernel computes and its arguments in order, for its header."""
    lines = [f"/* {name}: {k.doc}"]
    lines += [f" *   arg[{i}] {n} ({s.shape[0]}): {ARG_DOCS.get(n, n)}"
              for i, (n, s) in enumerate(k.inputs)]
    lines += [f" *   res[{i}] {n} ({m.shape[0]} x {m.shape[1]}, column-major)"
              for i, (n, m) in enumerate(k.outputs)]
    return "\n".join(lines) + " */"


def _work(fn: ca.Function) -> dict[str, int]:
    return {"arg": fn.sz_arg(), "res": fn.sz_res(), "iw": fn.sz_iw(), "w": fn.sz_w()}


def _kernel_entry(fn: ca.Function, k: Kernel, source: str, prefix: str) -> dict:
    body = source.split(f"/* {fn.name()}:", 1)[1].split("\n}\n", 1)[0] if \
        f"/* {fn.name()}:" in source else ""
    return {
        "name": fn.name(),
        "float_name": fn.name().replace(f"{prefix}_", C_FLOAT.kernel_prefix(prefix), 1),
        "doc": k.doc,
        "inputs": [{"name": n, "shape": [s.shape[0], 1]} for n, s in k.inputs],
        "outputs": [{"name": n, "shape": list(m.shape)} for n, m in k.outputs],
        "work": _work(fn),
        "ops": operation_counts_from_c(body),
    }


RENDER_STEPS = 5  # named steps of render_package besides one tick per kernel


def render_package(model: RobotModel, precision: str = "both",
                   progress: Progress = SILENT) -> dict[str, bytes]:
    """Every file of the package, in memory. ``precision``: double | float | both."""
    spec = model.spec
    with progress.step("kernel list"):
        klist = kernel_list(model)
    progress.tick()
    kernels = {k.name: k for k in klist}
    with progress.step(f"{len(klist)} kernels to CasADi"):
        fns = casadi_functions(model, klist, tick=progress.tick)
    problems = ill_posed(model, fns)
    if problems:
        raise ModelError(problems)
    env = template_env()
    docs = {fns[k.name].name(): kernel_comment(fns[k.name].name(), k) for k in klist}
    with progress.step("C kernels (" + ", ".join(t.name for t in c_targets(precision)) + ")"):
        # the double build's text is always made: the manifest's op counts come from it
        source, header = C_DOUBLE.emit(fns.values(), "kernels", spec.name, docs)
        files: dict[str, bytes] = {}
        for target in c_targets(precision):
            src, hdr = (source, header) if target is C_DOUBLE else \
                target.emit(fns.values(), "kernels", spec.name, docs)
            files[f"kernels{target.suffix}.c"] = src.encode()
            files[f"kernels{target.suffix}.h"] = hdr.encode()
        lane_names: list[str] = []
        if precision in ("double", "both"):  # the host's batches (emit/lanes.py)
            text, lane_names = lanes.lanes_source(list(fns.values()), spec.name, version())
            files[LANES_FILE] = text.encode()
    progress.tick()
    with progress.step("plant.py (numpy printer)"):
        files["plant.py"] = _plant(model, kernels).encode()
    progress.tick()
    with progress.step("controllers, firmware, plant step, manifest"):
        files.update(_files_from_manifest(model, precision, env, fns, klist, source, lane_names))
    progress.tick()
    return files


def _manifest(model: RobotModel, precision: str, fns: dict, klist: list, source: str,
              plant_entry: dict, casadi_names: list[str], lane_names: list[str]) -> dict:
    """The package's manifest document: every fact of the package, built first; the
    controller, firmware and deliverable templates render from it."""
    spec = model.spec
    p = len(model.A_D)
    return {
        "generator": MARKER,
        "schema": SCHEMA_VERSION,
        "robot": spec.name,
        "spec_file": Path(spec.path).name,
        "spec_sha256": spec.sha256,
        "spec_copy": SPEC_COPY,
        "versions": {"manipgen": version(), "sympy": sp.__version__,
                     "symengine": se.__version__, "casadi": ca.__version__},
        "precision": precision,
        "n": spec.n,
        "task": list(spec.task),
        "joints": [{"name": lk.joint_label, "link": lk.name, "type": lk.joint,
                    "position_limits": list(lk.limits.position) if lk.limits.position else None,
                    "velocity_limit": lk.limits.velocity, "torque_limit": lk.limits.torque}
                   for lk in spec.links],
        "codegen_options": {name: {**CODEGEN_OPTIONS, "avoid_stack": t.avoid_stack}
                            for name, t in C_TARGETS.items()},
        "a_k": [{"name": nm, "value": float(v)} for nm, v in zip(spec.uncertain, model.A_K,
                                                                 strict=True)],
        "a_d": [{"name": bp.name, "label": bp.label, "kind": bp.kind,
                 "formula": str(bp.formula), "value": bp.value}
                for bp in model.base.parameters],
        "kernels": [_kernel_entry(fns[k.name], k, source, spec.name) for k in klist],
        # the kernels kernels_lanes.c has four states at a time (<name>_lanes)
        "lanes": {"file": LANES_FILE, "width": LANES, "kernels": lane_names}
        if lane_names else None,
        # the same functions of q alone, with their derivatives (emit/casadi_file.py)
        "casadi_functions": {"file": CASADI_FILE, "names": casadi_names},
        "payload": ({"mass": spec.payload.mass, "position": list(spec.payload.position)}
                    if spec.payload else None),
        # the C names of each build's controller API (<prefix>_ctrl_init, <prefix>_real)
        "controller": {**controller_entry(spec.n, spec.m, p, len(spec.uncertain)),
                       "prefix": {t.name: t.controller_prefix(spec.name)
                                  for t in (C_DOUBLE, C_FLOAT)}},
        "protocol": protocol_entry(spec.n, spec.m, p, len(spec.uncertain),
                                   int(spec.sha256[:8], 16)),
        "plant_step": plant_entry,
    }


def _files_from_manifest(model: RobotModel, precision: str, env, fns: dict, klist: list,
          source: str, lane_names: list[str]) -> dict[str, bytes]:
    """The host plant step (its CasADi kernels give the manifest's plant_step entry),
    the manifest, and everything rendered from the manifest: controllers, firmware, the
    deliverable's README, build files and example."""
    files: dict[str, bytes] = {}
    # the host plant: double only, it never runs on the target
    step_src, step_hdr, plant_entry, plant_fns = _plant_step(env, model, fns)
    casadi_text, casadi_names = casadi_file.serialised([fns[k.name] for k in klist]
                                                       + plant_fns)
    manifest = _manifest(model, precision, fns, klist, source, plant_entry, casadi_names,
                         lane_names)
    for target in c_targets(precision):
        for rel, text in controller.render_controller(env, manifest, target).items():
            files[rel] = text.encode()
        if target.firmware:
            for rel, text in firmware.render_firmware(env, manifest).items():
                files[rel] = text.encode()
    files["plant_step.c"] = step_src.encode()
    files["plant_step.h"] = step_hdr.encode()
    files[CASADI_FILE] = casadi_text.encode()
    files["manifest.json"] = (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode()
    files.update(_deliverable(env, manifest, precision))
    # the spec itself, byte for byte (its sha256 is the manifest's): a package knows
    # what it was made from, wherever it is copied
    files[SPEC_COPY] = model.spec.text.encode("utf-8")
    return files


class ModelError(Exception):
    """The arm cannot be controlled in its task space; ``problems`` say why and what to
    change in the spec."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("; ".join(problems))


class PackageError(Exception):
    """A package cannot be written where asked; the message says why and what to do."""


def is_ours(directory: Path) -> bool:
    try:
        return json.loads((directory / "manifest.json").read_text()).get("generator") == MARKER
    except (OSError, ValueError, AttributeError):
        return False


def write_package(files: dict[str, bytes], out: Path) -> None:
    """Write atomically (contract.atomic): a complete temp dir is renamed into place, and
    only over a folder codegen made."""
    try:
        write_files(Path(out), files, is_ours, "a package made by codegen")
    except OutputError as exc:
        raise PackageError(str(exc)) from None
    except OSError as exc:
        raise PackageError(f"cannot write {out}: {exc.strerror or exc}") from None


def _example_start(joints: list[dict]) -> tuple[list[float], list[float]]:
    """A pose away from the straight-arm singularity, inside the limits, and the
    amplitude of the example's joint path about it (the manifest's joints)."""
    q0, amp = [], []
    for i, joint in enumerate(joints):
        rev = joint["type"] == "revolute"
        q = (0.5 + 0.1 * i) * (-1) ** i if rev else 0.1
        lim = joint["position_limits"]
        if lim is not None and not lim[0] < q < lim[1]:
            q = 0.5 * (lim[0] + lim[1])
        q0.append(q)
        amp.append(0.1 if rev else 0.01)
    return q0, amp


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


def _plant_step(env, model: RobotModel, fns: dict
                ) -> tuple[str, str, dict, list[ca.Function]]:
    """plant_step.c/.h: the forward-dynamics and sensor kernels (CasADi) and the
    Runge-Kutta steps over them (templates/plant_step_rk.c.j2), the manifest's
    plant_step entry, and the forward-dynamics and sensor functions."""
    spec = model.spec
    prefix = f"{spec.name}_plant"
    fd, sensors = plant_functions(spec.name, model.dyn.plant, model.q, fns["friction"],
                                  fns["fk_true"], fns["jacobian"], list(model.A_K), spec.n)
    fd_work, sensors_work = _work(fd), _work(sensors)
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
    coulomb = any(lk.coulomb != 0 for lk in spec.links)
    plant_rule = {"coulomb_friction": coulomb,
                  "parts": {m.part: {"order": m.order, "stages": m.stages} for m in METHODS}}
    methods = [{"part": m.part, "order": m.order, "stages": m.stages, "source": m.source,
                "stage_sums": [weighted(row) for row in m.A[1:]],
                "weight_sum": weighted(m.b)} for m in METHODS]
    ctx = dict(prefix=prefix, fd=fd.name(), sensors=sensors.name(), n=spec.n, methods=methods,
               revolute=[int(f.revolute) for f in model.dyn.plant.frames],
               increment_max=repr(INCREMENT_MAX), substeps=SUBSTEPS, coulomb=coulomb,
               usable=[{"order": m.order, "stages": m.stages, "part": m.part,
                        "max_step": repr(m.max_step)} for m in METHODS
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


def _deliverable(env, manifest: dict, precision: str) -> dict[str, bytes]:
    """What makes the package stand alone: README, build files and an example, from the
    manifest."""
    robot = manifest["robot"]
    target = C_FLOAT if precision in ("float", "both") else C_DOUBLE
    kp = target.kernel_prefix(robot)
    work = controller.kernel_work(manifest, ("mass", "fk", "jacobian", "jacobian_dot"))
    plant_work = manifest["plant_step"]["work"]
    c_name = {"q": "q", "cs": "cs", "q_dot": "qd", "a_k": "a_k"}
    entries = {k["name"]: k for k in manifest["kernels"]}
    ref_calls = [{"name": f"{kp}{kname}", "out": out,
                  "args": [c_name[i["name"]] for i in entries[f"{robot}_{kname}"]["inputs"]]}
                 for kname, out in (("fk", "x_d"), ("jacobian", "J"), ("jacobian_dot", "Jd"))]
    q0, amplitude = _example_start(manifest["joints"])
    a_d = [float(p["value"]) for p in manifest["a_d"]]
    a_k = [float(a["value"]) for a in manifest["a_k"]]
    ctx = dict(
        robot=robot, P=robot.upper(), version=manifest["versions"]["manipgen"],
        precision=target.name, suffix=target.suffix, kp=kp, cos=target.cos, sin=target.sin,
        cp=target.controller_prefix(robot),
        p=len(a_d), nk=len(a_k), a_d=[repr(x) for x in a_d] or ["0.0"],
        a_k=[repr(x) for x in a_k] or ["0.0"], q0=[repr(x) for x in q0],
        amplitude=[repr(x) for x in amplitude],
        tau_max=[repr(float(j["torque_limit"])) if j["torque_limit"] else NO_BOUND_TEXT
                 for j in manifest["joints"]], no_bound=NO_BOUND_TEXT,
        sz_arg=work["arg"], sz_res=work["res"], sz_iw=max(1, work["iw"]),
        sz_w=max(1, work["w"]),
        plant_sz_iw=max(1, plant_work["iw"]), plant_sz_w=max(1, plant_work["w"]),
        plant_sz_arg=max(4, plant_work["arg"]), plant_sz_res=max(3, plant_work["res"]),
        ref_calls=ref_calls)
    builds = ", ".join(t.name for t in c_targets(precision))
    readme = env.get_template("package/README.md.j2").render(
        m=manifest, joints=", ".join(f"{j['name']} ({j['type']})" for j in manifest["joints"]),
        a_k_names=", ".join(a["name"] for a in manifest["a_k"]), builds=builds,
        has_double=precision in ("double", "both"), has_float=precision in ("float", "both"),
        suffix=target.suffix, cp=target.controller_prefix(manifest["robot"]))
    return {"README.md": readme.encode(),
            "example_main.c": env.get_template("package/example_main.c.j2").render(**ctx).encode(),
            "CMakeLists.txt": env.get_template("package/CMakeLists.txt.j2").render(**ctx).encode(),
            "Makefile": env.get_template("package/Makefile.j2").render(**ctx).encode()}


def diff_package(files: dict[str, bytes], out: Path) -> list[str]:
    """Files that differ from (or are missing in, or extra in) the package on disk."""
    out = Path(out)
    differ = [rel for rel, data in sorted(files.items())
              if not (out / rel).is_file() or (out / rel).read_bytes() != data]
    if out.is_dir():
        on_disk = {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()
                   and "__pycache__" not in p.parts and p.suffix not in (".so", ".o")
                   and p.relative_to(out).parts[0] != "build"}
        differ += sorted(on_disk - set(files))
    return differ
