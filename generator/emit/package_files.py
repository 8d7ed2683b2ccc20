"""The generated package ``generated/<name>/``: rendering (pure) and atomic writing.

``render_package`` returns every file as bytes in memory; ``write_package`` moves a
complete temp dir into place, so a failed run leaves nothing half-written and an
existing package is replaced only by a complete new one; ``diff_package`` is what
``codegen --check`` reports.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import casadi as ca
import symengine as se
import sympy as sp

from contract.atomic import OutputError, write_files
from contract.manifest import (
    CASADI_FILE,
    LANES,
    LANES_FILE,
    MARKER,
    SCHEMA_VERSION,
    controller_entry,
    protocol_entry,
)

from ..numeric.kernels import Kernel, casadi_functions, kernel_list
from ..numeric.posed import ill_posed
from ..progress import SILENT, Progress
from ..robot_model import RobotModel
from ..symbolic.newton_euler import PARAM_NAMES
from . import casadi_file, controller, firmware, lanes
from .c import CODEGEN_OPTIONS, operation_counts_from_c
from .deliverables import render_deliverables
from .environment import template_env, version, work_sizes
from .mjcf import MJCF_FILE, render_mjcf
from .plant_files import render_plant_py, render_plant_step
from .targets import C_DOUBLE, C_FLOAT, C_TARGETS, c_targets

SPEC_COPY = "spec.yaml"
# Which template makes which file of a package, and the module that renders it (as
# acados_template lists its templates). The kernels' C (kernels*.c/.h, kernels_lanes.c,
# the CasADi half of plant_step.c/.h) is CasADi's, through emit/c.py and emit/lanes.py;
# functions.casadi is CasADi's serialisation; manifest.json and spec.yaml are written
# as data. The FMU's templates (fmu/) make a package's FMUs, not its files.
TEMPLATES = (
    ("plant.py.j2", ("plant.py",), "plant_files"),
    ("plant_step_rk.c.j2", ("plant_step.c",), "plant_files"),
    ("plant_step_rk.h.j2", ("plant_step.h",), "plant_files"),
    ("controller.c.j2", ("controller.c", "controller_float.c"), "controller"),
    ("controller.h.j2", ("controller.h", "controller_float.h"), "controller"),
    *((f"firmware/{name}.j2", (f"firmware/{name}",) + (
        (f"firmware/{firmware.ALSO_MAKES[name]}",) if name in firmware.ALSO_MAKES else ()),
       "firmware") for name in firmware.TEMPLATES),
    ("package/README.md.j2", ("README.md",), "deliverables"),
    ("package/example_main.c.j2", ("example_main.c",), "deliverables"),
    ("package/CMakeLists.txt.j2", ("CMakeLists.txt",), "deliverables"),
    ("package/Makefile.j2", ("Makefile",), "deliverables"),
    ("mujoco.xml.j2", ("mujoco.xml",), "mjcf"),
)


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


def _kernel_entry(fn: ca.Function, k: Kernel, source: str, prefix: str) -> dict:
    body = source.split(f"/* {fn.name()}:", 1)[1].split("\n}\n", 1)[0] if \
        f"/* {fn.name()}:" in source else ""
    return {
        "name": fn.name(),
        "float_name": fn.name().replace(f"{prefix}_", C_FLOAT.kernel_prefix(prefix), 1),
        "doc": k.doc,
        "inputs": [{"name": n, "shape": [s.shape[0], 1]} for n, s in k.inputs],
        "outputs": [{"name": n, "shape": list(m.shape)} for n, m in k.outputs],
        "work": work_sizes(fn),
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
        files["plant.py"] = render_plant_py(model, kernels).encode()
    progress.tick()
    with progress.step("controllers, firmware, plant step, manifest"):
        files.update(_files_from_manifest(model, precision, env, fns, klist, source, lane_names))
        # last: every other file's sha256, so that a later codegen can tell a file the
        # user edited since from one it wrote (write_package keeps the user's work)
        manifest = json.loads(files["manifest.json"])
        manifest["files"] = {rel: hashlib.sha256(data).hexdigest()
                             for rel, data in sorted(files.items()) if rel != "manifest.json"}
        files["manifest.json"] = (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode()
    progress.tick()
    return files


def _standard_values(model: RobotModel) -> dict[str, float]:
    pi = model.standard_parameters
    out = {f"{k}_{j + 1}": float(pi[j, c]) for j in range(model.spec.n)
           for c, k in enumerate(PARAM_NAMES)}
    for j, lk in enumerate(model.spec.links, start=1):
        for stem, v in (("fv", lk.viscous), ("fc", lk.coulomb), ("fo", lk.torque_offset)):
            if v is not None and (v > 0 or stem == "fo"):
                out[f"{stem}_{j}"] = float(v)
    return out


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
        # the standard parameters the a_d formulas are in, at the spec's values (about
        # each link frame's origin, the payload in the last link): what identification's
        # physically consistent fit stays nearest to where the data leaves it free
        "standard": _standard_values(model),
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
    step_src, step_hdr, plant_entry, plant_fns = render_plant_step(env, model, fns)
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
    files.update(render_deliverables(env, manifest, precision))
    # the spec itself, byte for byte (its sha256 is the manifest's): a package knows
    # what it was made from, wherever it is copied
    files[SPEC_COPY] = model.spec.text.encode("utf-8")
    # the arm for an engine the derivation did not make (hil-run sil --plant mujoco)
    files[MJCF_FILE] = render_mjcf(model.spec).encode()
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


def user_files(out: Path, files: dict[str, bytes]) -> tuple[list[str], list[str]]:
    """Of an existing package at ``out``: the files and folders the user added (a
    ``build/`` their make made, notes), which a new package keeps, and the files codegen
    wrote that the user edited since (their sha256 differs from the manifest's), which
    it would lose."""
    try:
        wrote = json.loads((out / "manifest.json").read_text()).get("files") or {}
    except (OSError, ValueError, AttributeError):
        wrote = {}
    added, edited = [], []
    for path in sorted(out.rglob("*")):
        rel = path.relative_to(out).as_posix()
        if any(rel.startswith(f"{a}/") for a in added) or path.is_dir() and any(
                k.startswith(f"{rel}/") for k in [*files, *wrote]):
            continue  # inside a kept folder, or a folder of codegen's (firmware/)
        if rel in files or rel in wrote or rel == "manifest.json" or "__pycache__" in rel:
            if rel in wrote and path.is_file() and \
                    hashlib.sha256(path.read_bytes()).hexdigest() != wrote[rel]:
                edited.append(rel)
            continue
        added.append(rel)
    return added, edited


def write_package(files: dict[str, bytes], out: Path) -> None:
    """Write atomically (contract.atomic): a complete temp dir is renamed into place, and
    only over a folder codegen made. What the user added to it is carried into the new
    package; a file of codegen's the user edited is never overwritten (refused, naming
    it)."""
    out = Path(out)
    added, edited = user_files(out, files) if is_ours(out) else ([], [])
    if edited:
        raise PackageError(f"{out}: you edited {', '.join(edited)} since codegen wrote it; "
                           "regenerating would lose the edit: copy your version elsewhere "
                           "(or delete the file to take codegen's), then run codegen again")
    try:
        write_files(out, files, is_ours, "a package made by codegen", carry=added)
    except OutputError as exc:
        raise PackageError(str(exc)) from None
    except OSError as exc:
        raise PackageError(f"cannot write {out}: {exc.strerror or exc}") from None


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
