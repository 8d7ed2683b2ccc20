"""The controller sources: RV, RVS and the baseline as C, from Jinja templates.

The struct layouts are data here (``config_fields``, ``state_fields``): the header
template prints them, the manifest records them, and host bindings (ctypes, the wire
protocol) rebuild the same layout from the manifest, checked against the C's own
``sizeof``. So the three can never drift apart silently.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import casadi as ca

from .spec import RobotSpec

# kernels the control laws call (their work sizes set the controller's workspace)
CONTROLLER_KERNELS = ("jacobian", "jacobian_dot", "jacobian_dot_v", "regressor_k",
                      "regressor_d")
KINDS = {"rv": 0, "rvs": 1, "baseline": 2}
SAFE_MODES = {"zero": 0, "gravity": 1}


@dataclass(frozen=True)
class Fault:
    name: str
    bit: int
    doc: str


FAULTS = (
    Fault("INPUT", 0x0001, "non-finite measurement or reference (latches safe mode)"),
    Fault("NUMERIC", 0x0002, "non-finite torque or adaptation rate (latches safe mode)"),
    Fault("SINGULAR", 0x0004, "J_hat past the singularity bound: damped inverse used"),
    Fault("SATURATED", 0x0008, "torque clipped at tau_max"),
    Fault("PROJECTED", 0x0010, "an estimate clamped into its [min, max] box"),
    Fault("SAFE_MODE", 0x0020, "safe torque output (a latched INPUT or NUMERIC fault)"),
    Fault("CONFIG", 0x0040, "config rejected by init"),
    Fault("WATCHDOG", 0x0080, "firmware: no valid measurement within the timeout"),
)


@dataclass(frozen=True)
class Field:
    name: str
    ctype: str  # "int32_t" | "real" | "uint16_t" | "uint32_t"
    count: int  # logical length (0 allowed)
    array: bool
    doc: str

    @property
    def size(self) -> int:  # C has no zero-length arrays
        return max(1, self.count)


def config_fields(n: int, m: int, p: int, nk: int) -> list[Field]:
    """The config struct, in C order. Matrices are column-major."""
    F = Field
    return [
        F("kind", "int32_t", 1, False, "0 RV, 1 RVS, 2 baseline"),
        F("safe_mode", "int32_t", 1, False, "0 zero torque, 1 gravity compensation"),
        F("projection", "int32_t", 1, False, "nonzero: clamp estimates into [min, max]"),
        F("ts", "real", 1, False, "control period Ts [s]"),
        F("alpha", "real", 1, False, "alpha of eq. 5 (RV) or eq. 14 (RVS)"),
        F("beta", "real", 1, False, "beta of eq. 12 (RV)"),
        F("cond_max", "real", 1, False, "singularity bound on cond_1(J_hat)"),
        F("damping", "real", 1, False, "mu of the damped inverse"),
        F("K", "real", n * n, True, "N x N gain of eq. 10"),
        F("Gamma_k", "real", nk * nk, True, "NK x NK kinematic adaptation gain"),
        F("Gamma_d", "real", p * p, True, "NA x NA dynamic adaptation gain"),
        F("W", "real", m * m, True, "M x M task weight (RVS)"),
        F("Kp", "real", m * m, True, "M x M task stiffness (baseline)"),
        F("Kd", "real", m * m, True, "M x M task damping (baseline)"),
        F("a_d0", "real", p, True, "initial a_d_hat"),
        F("a_k0", "real", nk, True, "initial a_k_hat"),
        F("a_d_min", "real", p, True, "projection box"),
        F("a_d_max", "real", p, True, "projection box"),
        F("a_k_min", "real", nk, True, "projection box"),
        F("a_k_max", "real", nk, True, "projection box"),
        F("tau_max", "real", n, True, "symmetric torque limits"),
    ]


def state_fields(n: int, p: int, nk: int) -> list[Field]:
    """The readable head of the state struct (after ``cfg``), in C order."""
    F = Field
    return [
        F("a_d_hat", "real", p, True, "dynamic estimate"),
        F("a_k_hat", "real", nk, True, "kinematic estimate"),
        F("s", "real", n, True, "s = q_dot - q_dot_r"),
        F("q_dot_r", "real", n, True, "reference joint velocity"),
        F("q_ddot_r", "real", n, True, "its exact time derivative"),
        F("tau", "real", n, True, "last torque"),
        F("cond", "real", 1, False, "cond_1 of J_hat (M = N) or J_hat J_hat^T (M < N)"),
        F("steps", "uint32_t", 1, False, "steps since init/reset"),
        F("flags", "uint16_t", 1, False, "flags raised by the last step"),
        F("latched", "uint16_t", 1, False, "OR of all flags since init/reset"),
    ]


def dims(spec: RobotSpec, p: int) -> dict[str, int]:
    return {"n": spec.n, "m": spec.m, "p": p, "nk": len(spec.uncertain)}


def render_controller(env, spec: RobotSpec, p: int, fns: dict[str, ca.Function],
                      version: str, precision: str) -> tuple[str, str]:
    """controller(.c, .h) text for ``precision`` (double | float)."""
    d = dims(spec, p)
    is_float = precision == "float"
    stem = "controller_float" if is_float else "controller"
    used = [fns[k] for k in CONTROLLER_KERNELS]
    ctx = dict(
        robot=spec.name, P=spec.name.upper(), version=version,
        spec_file=Path(spec.path).name,
        real="float" if is_float else "double",
        GUARD=f"{spec.name.upper()}_{stem.upper()}_H",
        header=f"{stem}.h", kernels_header="kernels_float.h" if is_float else "kernels.h",
        faults=FAULTS, cos="cosf" if is_float else "cos", sin="sinf" if is_float else "sin",
        config_fields=[_c(f, spec.name) for f in config_fields(**d)],
        state_fields=[_c(f, spec.name) for f in state_fields(d["n"], p, d["nk"])],
        sz_arg=max(f.sz_arg() for f in used), sz_res=max(f.sz_res() for f in used),
        sz_iw=max(f.sz_iw() for f in used), sz_w=max(f.sz_w() for f in used), **d)
    return (env.get_template("controller.c.j2").render(**ctx),
            env.get_template("controller.h.j2").render(**ctx))


def _c(f: Field, robot: str) -> Field:
    """The field with its C type spelled for the robot's real type."""
    return Field(f.name, f"{robot}_real" if f.ctype == "real" else f.ctype, f.count, f.array,
                 f.doc)


def manifest_entry(spec: RobotSpec, p: int) -> dict:
    d = dims(spec, p)
    return {
        "kinds": KINDS,
        "safe_modes": SAFE_MODES,
        "faults": [asdict(f) for f in FAULTS],
        "config_fields": [asdict(f) for f in config_fields(**d)],
        "state_fields": [asdict(f) for f in state_fields(d["n"], p, d["nk"])],
        "matrix_order": "column-major",
    }
