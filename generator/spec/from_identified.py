"""``codegen SPEC --identified FILE --spec-out NEW``: the spec with the link parameters
that ``hil-run identify --method pc-wls`` found (its ``standard:`` set).

The identified set is about each link frame's origin: m, h = m c and I_o. A spec gives
the centre of mass c = h / m and the inertia about it, I_c = I_o - m (|c|^2 E - c c^T)
(the parallel-axis theorem), so those are what is written, with the friction
coefficients. The identified set already holds the payload (the base parameters fitted
are the arm's with it), so the new spec has none. Parameters the data cannot determine
(a planar link's Ixx, say) are one physically consistent choice among many: the base
parameters, and so the dynamics, are the identified ones whatever the choice.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from contract import identified, located
from contract.located import InputError

from .robot import RobotSpec, SpecError, parse_spec

MASS_FLOOR = 1e-12  # kg: a link this light has no centre of mass to speak of
SNAP = 1e-12  # relative to the largest entry: below it an entry is the solver's rounding
TINY = located.MIN_MAGNITUDE  # the spec's smallest quantity: below it a value is 0
SOLVER_SLACK = 1e-6  # kg, N m s/rad, N m: a negative value within it is the solver's


def _standard(path: Path, robot: RobotSpec) -> dict[str, float]:
    """The ``standard:`` set of an identified file written for this spec."""
    try:
        data = located.load(path, "identified parameters").data
    except InputError as exc:
        raise SpecError(exc.problems) from None
    if not isinstance(data, dict):
        raise SpecError([f"{path}: not an identified-parameters file (hil-run identify)"])
    if not identified.fitted_for(data, robot.name, robot.sha256):
        raise SpecError([f"{path} was identified for {data.get(identified.ROBOT)!r} of "
                         f"another spec (sha256 {str(data.get(identified.SPEC))[:12]}), not this "
                         f"{robot.name} ({robot.sha256[:12]}): identify from runs of this "
                         "spec's package"])
    std = data.get(identified.STANDARD)
    if not isinstance(std, dict):
        raise SpecError([f"{path} has no standard link parameters: identify with --method "
                         "pc-wls, the method that finds a physically consistent set"])
    out = {}
    for k, v in std.items():
        if not isinstance(v, int | float) or isinstance(v, bool) or not np.isfinite(v):
            raise SpecError([f"{path}: standard.{k}: not a finite number ({v!r})"])
        out[str(k)] = float(v)
    return out


def _link(std: dict[str, float], j: int, path: Path) -> dict:
    """Link j's (1-based) mass, com, inertia about the com and friction, for the spec."""
    def get(name: str) -> float:
        key = f"{name}_{j}"
        if key not in std:
            raise SpecError([f"{path}: standard.{key} is missing"])
        return std[key]

    m = get("m")
    if m < -SOLVER_SLACK:  # an edit, not the solver's rounding: no link has it
        raise SpecError([f"{path}: standard.m_{j} = {m!r} kg: a mass cannot be negative "
                         "(PC-WLS finds none; an edited file?): identify again"])
    h = np.array([get("hx"), get("hy"), get("hz")])
    I_o = np.array([[get("Ixx"), get("Ixy"), get("Ixz")],
                    [get("Ixy"), get("Iyy"), get("Iyz")],
                    [get("Ixz"), get("Iyz"), get("Izz")]])
    c = h / m if m > MASS_FLOOR else np.zeros(3)
    I_c = I_o - max(m, 0.0) * (float(c @ c) * np.eye(3) - np.outer(c, c))
    # the solver meets J >= 0 to its tolerance, and the smallest set it was moved to
    # lies on the boundary (a mass on a line: the triangle inequality an equality):
    # principal moments clipped at zero and the largest at the sum of the others
    w, V = np.linalg.eigh(0.5 * (I_c + I_c.T))
    w = np.maximum(w, 0.0)
    w[2] = min(w[2], w[0] + w[1])
    I_c = (V * w) @ V.T
    # the solver's rounding (1e-17 where the data says 0, against the inertia about the
    # origin it came from) is no quantity: a zero; and so is what is under the spec's
    # smallest quantity
    c = np.where(np.abs(c) < max(SNAP * float(np.abs(c).max()), TINY), 0.0, c)
    scale = max(float(np.abs(I_o).max()), MASS_FLOOR)
    I_c = np.where(np.abs(I_c) < max(SNAP * scale, TINY), 0.0, I_c)
    out = {"mass": max(m, 0.0), "com": [float(x) for x in c],
           "inertia": {"xx": float(I_c[0, 0]), "yy": float(I_c[1, 1]),
                       "zz": float(I_c[2, 2]), "xy": float(I_c[0, 1]),
                       "xz": float(I_c[0, 2]), "yz": float(I_c[1, 2])}}
    fric = {k: std[f"{s}_{j}"] for k, s in (("viscous", "fv"), ("coulomb", "fc"))
            if f"{s}_{j}" in std}
    offset = std.get(f"fo_{j}")
    bad = [k for k, v in fric.items() if v < -SOLVER_SLACK]
    if bad:
        raise SpecError([f"{path}: link {j}'s {bad[0]} friction {fric[bad[0]]!r} is "
                         "negative: friction takes energy out; identify again"])
    if fric or offset is not None:
        out["friction"] = {k: max(v, 0.0) for k, v in fric.items()}
        if offset is not None:  # a constant torque: either sign
            out["friction"]["offset"] = float(offset)
    return out


def identified_spec(text: str, robot: RobotSpec, path: Path, source: str) -> str:
    """``text`` (the spec ``robot`` was read from) with ``path``'s identified link
    parameters; checked by the spec loader before it is returned."""
    std = _standard(path, robot)
    data = yaml.safe_load(text)
    if not isinstance(data, dict) or not isinstance(data.get("links"), list) \
            or "urdf" in data:
        raise SpecError([f"{source}: --identified rewrites a spec's links: give the spec "
                         "file itself (for a spec that names a URDF, write it out first "
                         "with codegen ARM.urdf --spec-out)"])
    for j, link in enumerate(data["links"], start=1):
        if isinstance(link, dict):
            new = _link(std, j, path)
            if isinstance(link.get("friction"), dict) and "friction" in new:
                # the spec's fixed shape (coulomb_width) stays; the values are the data's
                new["friction"] = {**link["friction"], **new["friction"]}
            link.update(new)
    data.pop("payload", None)
    head = (f"# {robot.name} with the link parameters identified in {path.name} "
            f"(hil-run identify --method pc-wls), from {Path(source).name}.\n"
            "# The payload is inside the last link's values; parameters the data could not "
            "determine\n# are one physically consistent choice (the dynamics are the "
            "identified ones whatever it is).\n")
    out = head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    parse_spec(out, f"the spec with {path.name}'s parameters")  # what is written loads
    return out
