"""URDF in: the serial chain from a base link to a tip link as a spec of convention
``urdf``, written out as YAML text that the ordinary spec reader then checks. A URDF
arm therefore yields the same RobotSpec, and the same package, as that YAML file would,
and the package carries the YAML (self-contained, hand-editable) as its spec copy.

Plain ``xml.etree`` rather than a URDF library: the model needs joints, origins, axes,
limits and inertials only, and the PyPI parsers pull in mesh and scene-graph
dependencies (yourdfpy: trimesh, lxml) for the visual and collision parts we ignore.
Files with a DOCTYPE or entities are refused (no URDF needs them; they are how XML
bombs and external-entity reads work).

What is taken (docs/spec.md, "URDF"):
- revolute, continuous and prismatic joints become links of the spec; joint i's
  origin (xyz, rpy) is link i's ``origin``, its axis the ``axis``;
- fixed joints are merged: their transform into the next joint's origin (or into the
  tool offset after the last moving joint), their child link's inertia into the moving
  link it is rigidly attached to (links fixed to the base move nothing and are dropped);
- inertials are turned from the inertial frame into the link frame (I = R I' R^T about
  the COM); limits give position (not for continuous joints), velocity and effort;
  ``dynamics`` damping and friction give viscous and Coulomb friction.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contract.located import InputError, read_bounded, robot_name_from

from ..floats import dot, matmul

MAX_BYTES = 16 << 20  # a URDF with meshes referenced, not inlined, is far smaller
MOVING = ("revolute", "continuous", "prismatic")
SNAP = 1e-6  # rad: an angle this close to a multiple of pi/2 is that multiple
AXIS_SNAP = 1e-9


class URDFError(InputError):
    """Problems in a URDF file, one line each."""


@dataclass
class _Body:
    mass: float
    com: np.ndarray  # in the body's frame
    inertia: np.ndarray  # about the COM, in the body's frame

    def moved(self, R: np.ndarray, p: np.ndarray) -> _Body:
        """The same body seen from a frame where its own frame sits at (R, p)."""
        return _Body(self.mass, p + matmul(R, self.com), matmul(matmul(R, self.inertia), R.T))

    def plus(self, other: _Body) -> _Body:
        """Two rigid bodies as one (parallel-axis theorem about the common COM)."""
        m = self.mass + other.mass
        if m == 0:
            return _Body(0.0, np.zeros(3), np.zeros((3, 3)))
        c = (self.mass * self.com + other.mass * other.com) / m
        total = np.zeros((3, 3))
        for b in (self, other):
            d = b.com - c
            total += b.inertia + b.mass * (dot(d, d) * np.eye(3) - np.outer(d, d))
        return _Body(m, c, total)


def _rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, spp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                               math.cos(y), math.sin(y))
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, spp], [0, 1, 0], [-spp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return matmul(matmul(Rz, Ry), Rx)


def _rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw of R = Rz(y) Ry(p) Rx(r)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:  # gimbal lock: put it all in yaw
        return 0.0, pitch, math.atan2(-R[0, 1], R[1, 1])
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def angle_text(a: float) -> str:
    """An angle as spec text: an exact multiple of pi/2 where it is one to SNAP."""
    k = round(a / (math.pi / 2))
    if abs(a - k * math.pi / 2) < SNAP:
        return {0: "0", 1: "pi/2", -1: "-pi/2", 2: "pi", -2: "-pi", 3: "3*pi/2",
                -3: "-3*pi/2", 4: "2*pi", -4: "-2*pi"}.get(k, f"{k}*pi/2")
    return repr(float(a))


def _snap(v: float, tol: float) -> float:
    for target in (0.0, 1.0, -1.0):
        if abs(v - target) < tol:
            return target
    return v


class _Reader:
    def __init__(self, path: Path):
        self.path = path
        self.problems: list[str] = []

    def error(self, where: str, message: str) -> None:
        self.problems.append(f"{self.path}: {where}: {message}")

    def floats(self, el: ET.Element | None, attr: str, count: int, where: str,
               default: tuple[float, ...] | None = None) -> np.ndarray | None:
        if el is None or el.get(attr) is None:
            if default is None:
                self.error(where, f"missing {attr}")
                return None
            return np.array(default, float)
        text = el.get(attr, "")
        try:
            vals = [float(t) for t in text.split()]
        except ValueError:
            self.error(where, f"{attr}={text[:60]!r}: expected {count} numbers")
            return None
        if len(vals) != count or not all(math.isfinite(v) and abs(v) <= 1e9 for v in vals):
            self.error(where, f"{attr}={text[:60]!r}: expected {count} finite numbers")
            return None
        return np.array(vals)

    def origin(self, el: ET.Element, where: str) -> tuple[np.ndarray, np.ndarray]:
        o = el.find("origin")
        xyz = self.floats(o, "xyz", 3, where + " origin", (0.0, 0.0, 0.0))
        rpy = self.floats(o, "rpy", 3, where + " origin", (0.0, 0.0, 0.0))
        return (xyz if xyz is not None else np.zeros(3)), (rpy if rpy is not None
                                                           else np.zeros(3))


def read_urdf(path: str | Path) -> ET.Element:
    path = Path(path)
    try:
        data = read_bounded(path, MAX_BYTES, "URDF")
    except InputError as exc:
        raise URDFError([p + (" (a URDF references its meshes, it does not hold them)"
                              if "too large" in p else "") for p in exc.problems]) from None
    if re.search(rb"<!(DOCTYPE|ENTITY)", data):
        raise URDFError([f"{path}: has a DOCTYPE or ENTITY declaration; a URDF needs "
                         "neither (remove it)"])
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise URDFError([f"{path}: not well-formed XML ({exc})"]) from None
    if root.tag != "robot":
        raise URDFError([f"{path}: the root element is <{root.tag}>, a URDF's is <robot>"])
    return root


def _body(r: _Reader, link: ET.Element, name: str) -> _Body:
    inertial = link.find("inertial")
    if inertial is None:
        return _Body(0.0, np.zeros(3), np.zeros((3, 3)))
    where = f"link '{name}' inertial"
    mass_el = inertial.find("mass")
    mass = r.floats(mass_el, "value", 1, where + " mass")
    xyz, rpy = r.origin(inertial, where)
    I = inertial.find("inertia")
    comps = {}
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        v = r.floats(I, key, 1, where + " inertia", (0.0,))
        comps[key] = float(v[0]) if v is not None else 0.0
    if mass is None:
        return _Body(0.0, np.zeros(3), np.zeros((3, 3)))
    if mass[0] < 0:
        r.error(where, f"mass {mass[0]:g} is negative")
    tensor = np.array([[comps["ixx"], comps["ixy"], comps["ixz"]],
                       [comps["ixy"], comps["iyy"], comps["iyz"]],
                       [comps["ixz"], comps["iyz"], comps["izz"]]])
    R = _rpy_matrix(*rpy)
    return _Body(float(mass[0]), xyz, matmul(matmul(R, tensor), R.T))


@dataclass
class _Tree:
    """A URDF's links and joints, indexed for walking: by name, each child link's joint,
    each link's children and the joints below it."""

    links: dict[str, ET.Element]
    joints: list[ET.Element]
    by_child: dict[str, ET.Element]
    children: dict[str, list[str]]
    joints_of: dict[str, list[ET.Element]]


def _tree(r: _Reader, root: ET.Element) -> _Tree:
    """Step 1: every link and joint, checked to form a tree."""
    links: dict[str, ET.Element] = {}
    for el in root.findall("link"):
        lname = el.get("name")
        if not lname:
            r.error("<link>", "a link without a name")
        elif lname in links:
            r.error(f"link '{lname}'", "defined twice")
        links[lname or ""] = el
    tree = _Tree(links, root.findall("joint"), {}, {}, {})
    for j in tree.joints:
        parent, child = j.find("parent"), j.find("child")
        name = j.get("name", "?")
        if parent is None or child is None or not parent.get("link") or not child.get("link"):
            r.error(f"joint '{name}'", "needs <parent link=...> and <child link=...>")
            continue
        missing = [x for x in (parent.get("link"), child.get("link")) if x not in links]
        if missing:
            r.error(f"joint '{name}'", f"names link '{missing[0]}', which is not defined")
            continue
        if child.get("link") in tree.by_child:
            r.error(f"joint '{name}'", f"link '{child.get('link')}' has two parent joints "
                                       "(a URDF is a tree)")
            continue
        tree.by_child[child.get("link")] = j
        tree.children.setdefault(parent.get("link"), []).append(child.get("link"))
        tree.joints_of.setdefault(parent.get("link"), []).append(j)
    if r.problems:
        raise URDFError(r.problems)
    return tree


def _ends(tree: _Tree, path: Path, base: str | None, tip: str | None) -> tuple[str, str]:
    """Step 2: the base (the one root unless given) and the tip (the one leaf below the
    base unless given)."""
    roots = [n for n in tree.links if n not in tree.by_child]
    base = base or (roots[0] if len(roots) == 1 else None)
    if base is None:
        shown = f" ({', '.join(roots[:5])})" if roots else ""
        raise URDFError([f"{path}: {len(roots)} root links{shown}: name the base with "
                         "--base" if roots else f"{path}: the robot has no links"])
    if tip is None:
        leaves, stack = [], [base]
        while stack:
            n = stack.pop()
            kids = tree.children.get(n, [])
            stack.extend(kids)
            if not kids:
                leaves.append(n)
        if len(leaves) != 1:
            raise URDFError([f"{path}: the tree below '{base}' has {len(leaves)} leaf links "
                             f"({', '.join(sorted(leaves)[:6])}): name the tip with --tip"])
        tip = leaves[0]
    for which, name in (("base", base), ("tip", tip)):
        if name not in tree.links:
            near = ", ".join(sorted(tree.links)[:12])
            raise URDFError([f"{path}: no link '{name}' for the {which} (links: {near})"])
    return base, tip


def _path(tree: _Tree, path: Path, base: str, tip: str) -> list[ET.Element]:
    """Step 3: the joints from base to tip."""
    seq: list[ET.Element] = []
    n = tip
    while n != base:
        j = tree.by_child.get(n)
        if j is None:
            raise URDFError([f"{path}: '{tip}' is not below '{base}' (the chain up from "
                             f"'{tip}' ends at '{n}')"])
        seq.append(j)
        n = j.find("parent").get("link")
        if len(seq) > len(tree.joints):
            raise URDFError([f"{path}: the joints form a loop"])
    seq.reverse()
    return seq


def _hanging(r: _Reader, tree: _Tree, on_chain: set[int], link: str) -> _Body:
    """Bodies fixed to ``link`` off the chain (a flange, a camera), in its frame; a
    moving joint off the chain (a gripper's finger) is locked at its zero."""
    total = _Body(0.0, np.zeros(3), np.zeros((3, 3)))
    stack = [(link, np.eye(3), np.zeros(3))]
    seen = {link}
    while stack:  # iterative: a long fixed chain must not exhaust the recursion limit
        name, R, p = stack.pop()
        for j in tree.joints_of.get(name, []):
            child = j.find("child").get("link")
            if id(j) in on_chain or child in seen:
                continue
            seen.add(child)
            xyz, rpy_ = r.origin(j, f"joint '{j.get('name', '?')}'")
            R2, p2 = matmul(R, _rpy_matrix(*rpy_)), p + matmul(R, xyz)
            total = total.plus(_body(r, tree.links[child], child).moved(R2, p2))
            stack.append((child, R2, p2))
    return total


def _axis(r: _Reader, j: ET.Element, where: str) -> np.ndarray:
    """A moving joint's unit axis, snapped to the frame's axes within AXIS_SNAP."""
    axis = r.floats(j.find("axis"), "xyz", 3, where + " axis", (1.0, 0.0, 0.0))
    if axis is None or np.linalg.norm(axis) == 0:
        r.error(where, "axis xyz must be a non-zero vector")
        axis = np.array([0.0, 0.0, 1.0])
    axis = axis / np.linalg.norm(axis)
    axis = np.array([_snap(v, AXIS_SNAP) for v in axis])
    return axis / np.linalg.norm(axis)


def _limits(r: _Reader, j: ET.Element, kind: str, where: str) -> dict:
    """<limit>: position (revolute, prismatic), velocity and effort (torque)."""
    limit = j.find("limit")
    limits: dict = {}
    if kind in ("revolute", "prismatic"):
        lo = r.floats(limit, "lower", 1, where + " limit", (0.0,))
        hi = r.floats(limit, "upper", 1, where + " limit", (0.0,))
        if lo is not None and hi is not None and lo[0] > hi[0]:
            r.error(where + " limit", f"lower {lo[0]:g} is above upper {hi[0]:g}")
        elif lo is not None and hi is not None and lo[0] < hi[0]:
            limits["position"] = [float(lo[0]), float(hi[0])]
    for attr, key in (("velocity", "velocity"), ("effort", "torque")):
        v = r.floats(limit, attr, 1, where + " limit", (0.0,))
        if v is not None and v[0] > 0:
            limits[key] = float(v[0])
    return limits


def _friction(r: _Reader, j: ET.Element, where: str) -> dict:
    """<dynamics>: damping (viscous) and friction (Coulomb)."""
    dyn = j.find("dynamics")
    friction = {}
    for attr, key in (("damping", "viscous"), ("friction", "coulomb")):
        v = r.floats(dyn, attr, 1, where + " dynamics", (0.0,))
        if v is not None and v[0] > 0:
            friction[key] = float(v[0])
    return friction


def chain(root: ET.Element, path: Path, base: str | None, tip: str | None) -> dict:
    """The spec data (links, tool, name) of the serial chain base -> tip: the tree, its
    ends, the path between them, then each joint on it, fixed joints merged into the
    moving link before them."""
    r = _Reader(path)
    tree = _tree(r, root)
    base, tip = _ends(tree, path, base, tip)
    seq = _path(tree, path, base, tip)
    on_chain = {id(j) for j in seq}
    out_links: list[dict] = []
    # the pending fixed transform since the last moving joint, and the body rigidly
    # attached to the current moving link, both in that link's frame
    R_acc, p_acc = np.eye(3), np.zeros(3)
    for j in seq:
        jname = j.get("name", "?")
        kind = j.get("type", "")
        where = f"joint '{jname}'"
        if kind not in MOVING + ("fixed",):
            r.error(where, f"type '{kind}' is not supported in a serial arm (allowed: "
                           "revolute, continuous, prismatic, fixed)")
            continue
        if j.find("mimic") is not None:
            r.error(where, "mimic joints are not supported: each joint is one coordinate")
        xyz, rpy = r.origin(j, where)
        R_j = _rpy_matrix(*rpy)
        # the joint frame in the current link's frame: the pending fixed part, then this
        R_tot, p_tot = matmul(R_acc, R_j), p_acc + matmul(R_acc, xyz)
        child = j.find("child").get("link")
        body = _body(r, tree.links[child], child).plus(_hanging(r, tree, on_chain, child))
        if kind == "fixed":
            R_acc, p_acc = R_tot, p_tot
            if out_links:
                out_links[-1]["body"] = out_links[-1]["body"].plus(body.moved(R_acc, p_acc))
            continue
        out_links.append({"name": _identifier(child), "joint": "prismatic" if kind ==
                          "prismatic" else "revolute", "xyz": p_tot, "rpy": _rpy_of(R_tot),
                          "axis": _axis(r, j, where), "body": body,
                          "limits": _limits(r, j, kind, where),
                          "friction": _friction(r, j, where), "urdf_joint": jname})
        R_acc, p_acc = np.eye(3), np.zeros(3)
    if r.problems:
        raise URDFError(r.problems)
    if not out_links:
        raise URDFError([f"{path}: no moving joint between '{base}' and '{tip}'"])
    return {"name": root.get("name", ""), "links": out_links, "tool": p_acc,
            "tool_rotation": R_acc, "base": base, "tip": tip}


def _identifier(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", name)
    s = s if s and (s[0].isalpha() or s[0] == "_") else f"l_{s}"
    return s[:32]


# rounding left by turning an inertial frame into the link's (cos(pi/2) of a URDF's
# 1.57079632679): products of inertia of 1e-16 beside moments of 1e-3, which the spec
# refuses as too small to be a quantity (the float build would flush them); below these
# they are written as 0
INERTIA_NOISE = 1e-12  # of the tensor's largest entry
COM_NOISE = 1e-12  # m


def _denoised(I: np.ndarray, com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: N803
    scale = float(np.max(np.abs(I))) if I.size else 0.0
    I = np.where(np.abs(I) < INERTIA_NOISE * scale, 0.0, I)  # noqa: N806
    return I, np.where(np.abs(com) < COM_NOISE, 0.0, com)


def _num(v: float) -> str:
    v = float(v)
    return "0.0" if v == 0 else repr(v)


def _vec(v) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def spec_text(urdf: str | Path, base: str | None = None, tip: str | None = None,
              name: str | None = None, task: list[str] | None = None,
              uncertain: list[str] | None = None, extra: str = "",
              keys: dict | None = None) -> str:
    """The YAML spec (convention urdf) of the chain ``base`` -> ``tip`` of ``urdf``;
    ``extra``: more top-level YAML (payload, gravity, description) appended as is;
    ``keys``: top-level values (of a spec that points to the URDF) written in place of
    the defaults, checked by the spec reader like any other."""
    keys = dict(keys or {})
    path = Path(urdf)
    root = read_urdf(path)
    c = chain(root, path, base, tip)
    robot_name = keys.pop("name", None) or name or robot_name_from(c["name"] or path.stem)
    where = f"URDF {path.name}, {c['base']} -> {c['tip']}"
    lines = [f"# From {path.name}: the chain {c['base']} -> {c['tip']} (codegen's URDF reader:",
             "# fixed joints merged, inertias about the COM in each link's frame).",
             f"name: {robot_name}",
             f"source: {_quote(where)}",
             "convention: urdf",
             "links:"]
    for lk in c["links"]:
        b: _Body = lk["body"]
        I, com = _denoised(b.inertia, b.com)
        lines += [f"  - name: {lk['name']}",
                  f"    joint_name: {_quote(lk['urdf_joint'])}   # the URDF's joint",
                  f"    joint: {lk['joint']}",
                  f"    origin: {{xyz: {_vec(lk['xyz'])}, rpy: "
                  f"[{', '.join(angle_text(a) for a in lk['rpy'])}]}}",
                  f"    axis: {_vec(lk['axis'])}",
                  f"    mass: {_num(b.mass)}",
                  f"    com: {_vec(com)}",
                  f"    inertia: {{xx: {_num(I[0, 0])}, yy: {_num(I[1, 1])}, "
                  f"zz: {_num(I[2, 2])}, xy: {_num(I[0, 1])}, xz: {_num(I[0, 2])}, "
                  f"yz: {_num(I[1, 2])}}}"]
        if lk["friction"]:
            lines.append("    friction: {" + ", ".join(f"{k}: {_num(v)}" for k, v in
                                                     lk["friction"].items()) + "}")
        if lk["limits"]:
            parts = []
            for k, v in lk["limits"].items():
                parts.append(f"{k}: {_vec(v) if isinstance(v, list) else _num(v)}")
            lines.append("    limits: {" + ", ".join(parts) + "}")
    R_tool = np.asarray(c["tool_rotation"], dtype=float)
    if np.allclose(R_tool, np.eye(3), atol=1e-12):
        lines.append(f"tool: {{offset: {_vec(c['tool'])}}}")
    else:  # the --tip frame's rotation from the last moving link's: a pose task tracks it
        lines.append(f"tool: {{offset: {_vec(c['tool'])}, rpy: "
                     f"[{', '.join(angle_text(a) for a in _rpy_of(R_tool))}]}}")
    # default: the tool position, as many coordinates as the arm has joints up to three
    if "task" not in keys:
        lines.append(f"task: [{', '.join(task or ['x', 'y', 'z'][:len(c['links'])])}]")
    if uncertain:
        lines.append(f"kinematics: {{uncertain: [{', '.join(uncertain)}]}}")
    if keys:
        import yaml

        lines.append(yaml.safe_dump(keys, default_flow_style=None, sort_keys=False).rstrip())
    text = "\n".join(lines) + "\n"
    return text + (extra if not extra or extra.endswith("\n") else extra + "\n")


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'
