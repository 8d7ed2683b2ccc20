"""The controller sources: RV, RVS and the baseline as C, from Jinja templates.

The struct layouts are data in ``contract.manifest`` (``config_fields``,
``state_fields``): the header template prints them, the manifest records them, and
host bindings (ctypes, the wire protocol) rebuild the same layout from the manifest,
checked against the C's own ``sizeof``. So the three can never drift apart silently.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from contract.manifest import (
    FAULTS,
    KINDS,
    SAFE_MODE_DOCS,
    SAFE_MODES,
    Field,
    config_fields,
    controller_entry,
    state_fields,
)

from ..spec import RobotSpec
from .targets import CTarget

# kernels the control laws call (their work sizes set the controller's workspace)
CONTROLLER_KERNELS = ("jacobian", "jacobian_dot", "jacobian_dot_v", "regressor_k",
                      "regressor_d")


def dims(spec: RobotSpec, p: int) -> dict[str, int]:
    return {"n": spec.n, "m": spec.m, "p": p, "nk": len(spec.uncertain)}


def render_controller(env, spec: RobotSpec, p: int, fns: dict[str, ca.Function],
                      version: str, target: CTarget) -> dict[str, str]:
    """controller{suffix}.c and .h of ``target``, by file name."""
    d = dims(spec, p)
    stem = f"controller{target.suffix}"
    # a pose task also calls its task_error kernel (docs/controllers.md, "Pose task")
    used = [fns[k] for k in CONTROLLER_KERNELS + (("task_error",) if spec.orientation else ())]
    ctx = dict(
        robot=spec.name, P=spec.name.upper(), version=version,
        spec_file=Path(spec.path).name,
        real=target.real,
        GUARD=f"{spec.name.upper()}_{stem.upper()}_H",
        header=f"{stem}.h", kernels_header=f"kernels{target.suffix}.h",
        kp=target.kernel_prefix(spec.name),
        faults=FAULTS, kinds=KINDS, safe_modes=SAFE_MODES, safe_mode_docs=SAFE_MODE_DOCS,
        cos=target.cos, sin=target.sin, pose=spec.orientation,
        config_fields=[_c(f, spec.name) for f in config_fields(**d)],
        state_fields=[_c(f, spec.name) for f in state_fields(d["n"], p, d["nk"])],
        sz_arg=max(f.sz_arg() for f in used), sz_res=max(f.sz_res() for f in used),
        sz_iw=max(f.sz_iw() for f in used), sz_w=max(f.sz_w() for f in used), **d)
    return {f"{stem}.{t.split('.')[1]}": env.get_template(t).render(**ctx)
            for t in target.templates}


def _c(f: Field, robot: str) -> Field:
    """The field with its C type spelled for the robot's real type."""
    return Field(f.name, f"{robot}_real" if f.ctype == "real" else f.ctype, f.count, f.array,
                 f.doc)


def manifest_entry(spec: RobotSpec, p: int) -> dict:
    return controller_entry(**dims(spec, p))
