"""The controller sources: RV, RVS and the baseline as C, from Jinja templates that
render from the package's manifest.

The struct layouts are data in ``contract.manifest`` (``config_fields``,
``state_fields``): the manifest records them, the header template prints them from the
manifest, and host bindings (ctypes, the wire protocol) rebuild the same layout from
the manifest, checked against the C's own ``sizeof``. So the three can never drift apart
silently.
"""

from __future__ import annotations

from contract.manifest import SAFE_MODE_DOCS
from contract.task import is_pose

from .targets import CTarget
from .trig import sincos_c

# kernels the control laws call (their work sizes set the controller's workspace)
CONTROLLER_KERNELS = ("jacobian", "jacobian_dot", "jacobian_dot_v", "regressor_k",
                      "regressor_d")


def dims(manifest: dict) -> dict[str, int]:
    """n, m, p, nk of a package."""
    return {"n": manifest["n"], "m": len(manifest["task"]), "p": len(manifest["a_d"]),
            "nk": len(manifest["a_k"])}


def kernel_work(manifest: dict, kernels: tuple[str, ...]) -> dict[str, int]:
    """The largest work sizes (arg, res, iw, w) of the named kernels, from the manifest."""
    entries = {k["name"]: k["work"] for k in manifest["kernels"]}
    used = [entries[f"{manifest['robot']}_{k}"] for k in kernels]
    return {key: max(w[key] for w in used) for key in ("arg", "res", "iw", "w")}


def render_controller(env, manifest: dict, target: CTarget) -> dict[str, str]:
    """controller{suffix}.c and .h of ``target``, by file name."""
    robot, ctrl = manifest["robot"], manifest["controller"]
    d = dims(manifest)
    stem = f"controller{target.suffix}"
    pose = is_pose(manifest["task"])
    # a pose task also calls its task_error kernel (docs/controllers.md, "Pose task")
    work = kernel_work(manifest, CONTROLLER_KERNELS + (("task_error",) if pose else ()))
    ctx = dict(
        robot=robot, P=robot.upper(), version=manifest["versions"]["manipgen"],
        spec_file=manifest["spec_file"],
        real=target.real,
        GUARD=f"{robot.upper()}_{stem.upper()}_H",
        header=f"{stem}.h", kernels_header=f"kernels{target.suffix}.h",
        kp=target.kernel_prefix(robot), cp=target.controller_prefix(robot),
        faults=ctrl["faults"], kinds=ctrl["kinds"], safe_modes=ctrl["safe_modes"],
        safe_mode_docs=SAFE_MODE_DOCS, cos=target.cos, sin=target.sin, pose=pose,
        portable_trig=target.portable_trig, sincos=sincos_c() if target.portable_trig else "",
        config_fields=[_c_typed(f, target.controller_prefix(robot)) for f in ctrl["config_fields"]],
        state_fields=[_c_typed(f, target.controller_prefix(robot)) for f in ctrl["state_fields"]],
        sz_arg=work["arg"], sz_res=work["res"], sz_iw=work["iw"], sz_w=work["w"], **d)
    return {f"{stem}.{t.split('.')[1]}": env.get_template(t).render(**ctx)
            for t in target.templates}


def _c_typed(f: dict, cp: str) -> dict:
    """A manifest field with its C type spelled for the build's real type (``cp``: the
    controller prefix), and its C size (no zero-length arrays)."""
    return {**f, "ctype": f"{cp}_real" if f["ctype"] == "real" else f["ctype"],
            "size": max(1, f["count"])}
