"""Robot spec: ``robots/*.yaml`` -> a typed, validated :class:`RobotSpec`.

Configuration is data, validated at the edge: the strict loader of
``contract.located`` (shared with the runner's scenarios) turns every mistake into one
located message ``file:line: key.path: what is wrong (allowed: ...)``, collected into
a single :class:`SpecError`, so a user fixes a whole file in one pass. The spec format
is described in docs/spec.md.

Ranges: a number past the physical bounds below is refused here, so the symbolic and
numeric stages only ever see arms whose numbers fit a double with room to spare.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from contract.located import (
    ROBOT_NAME_RULE,
    Angle,
    Checker,
    InputError,
    describe,
    is_identifier,
    is_robot_name,
)
from contract.located import load as load_yaml
from contract.located import parse as parse_yaml
from contract.task import ORIENTATION, PLANAR_TASK, SPATIAL_TASK

CONVENTIONS = ("planar", "dh", "mdh", "urdf")
JOINT_TYPES = ("revolute", "prismatic")
MAX_LINKS = 12  # beyond this the symbolic derivation takes too long to be useful
MAX_LENGTH = 100.0  # m
MAX_MASS = 1.0e5  # kg
MAX_INERTIA = 1.0e5  # kg m^2
MAX_GRAVITY = 1.0e3  # m/s^2
MAX_OFFSET = 1.0e5  # N m (N): a friction's constant torque
MAX_WIDTH = 1.0e3  # rad/s (m/s): the speed over which a smooth Coulomb friction turns
FRICTION_KEYS = ("viscous", "coulomb", "offset", "coulomb_width")
TOP_KEYS = ("name", "description", "source", "convention", "gravity", "links", "tool",
            "payload", "task", "kinematics", "urdf")
LINK_KEYS_COMMON = ("name", "joint_name", "joint", "mass", "com", "inertia", "friction",
                    "limits")
LINK_KEYS = {
    "planar": LINK_KEYS_COMMON + ("length", "offset"),
    "dh": LINK_KEYS_COMMON + ("a", "alpha", "d", "theta"),
    "mdh": LINK_KEYS_COMMON + ("a", "alpha", "d", "theta"),
    # URDF's frames: joint i's origin (xyz, rpy) in link i-1's frame, then the motion
    # about/along its axis; link i's frame is the joint's (docs/spec.md, "URDF")
    "urdf": LINK_KEYS_COMMON + ("origin", "axis"),
}
ORIGIN_KEYS = ("xyz", "rpy")
INERTIA_KEYS = ("xx", "yy", "zz", "xy", "xz", "yz")


class SpecError(InputError):
    """All problems found in one spec file; ``str()`` gives one located line each."""


# --------------------------------------------------------------------------- types


@dataclass(frozen=True)
class Limits:
    position: tuple[float, float] | None
    velocity: float | None
    torque: float | None


@dataclass(frozen=True)
class Link:
    """One link and the joint that moves it (joint i moves link i)."""

    name: str
    joint: str  # "revolute" | "prismatic"
    # geometry; planar: a = length, theta = offset (angle for revolute,
    # displacement offset for prismatic along the link's x axis)
    a: float
    alpha: Angle
    d: float
    theta: Angle
    offset: float  # prismatic joint displacement offset (d for DH, along x for planar)
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]  # 3x3 about the COM, link frame
    viscous: float
    coulomb: float
    limits: Limits
    # convention "urdf" only: the joint origin in the previous link's frame and the axis
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[Angle, Angle, Angle] = field(default=(Angle(0.0, "0"),) * 3)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    # the joint's own name where it has one (a URDF's <joint name>); else the link's
    joint_name: str | None = None
    # friction: offset, a constant torque (a torque sensor's bias), a parameter where
    # given (None: no such term); coulomb_width > 0: Coulomb's sign(q_dot) smoothed to
    # tanh(q_dot / coulomb_width), a fixed shape, not a parameter
    torque_offset: float | None = None
    coulomb_width: float = 0.0

    @property
    def joint_label(self) -> str:
        """What the joint is called in the manifest, plant.py and messages."""
        return self.joint_name or self.name


@dataclass(frozen=True)
class Payload:
    mass: float
    position: tuple[float, float, float]  # in the last link's frame


@dataclass(frozen=True)
class RobotSpec:
    """A validated manipulator description. Lengths in m, masses in kg, SI throughout."""

    name: str
    description: str
    source: str
    convention: str
    gravity: tuple[float, float, float]
    links: tuple[Link, ...]
    tool: tuple[float, float, float]
    payload: Payload | None
    task: tuple[str, ...]
    uncertain: tuple[str, ...]  # names of the kinematic parameters in a_k, in order
    path: str = ""
    sha256: str = ""
    kinematic_names: tuple[str, ...] = field(default=())
    text: str = field(default="", repr=False, compare=False)  # the file as read
    # tool.rpy: the tool frame's constant rotation from the last link's (a URDF's fixed
    # joints up to --tip); a pose task tracks the tool frame
    tool_rpy: tuple[Angle, Angle, Angle] = field(default=(Angle(0.0, "0"),) * 3)

    @property
    def n(self) -> int:
        return len(self.links)

    @property
    def m(self) -> int:
        return len(self.task)

    @property
    def orientation(self) -> bool:
        """The task ends in the tool's orientation (rx, ry, rz: a rotation vector)."""
        return self.task[-3:] == ORIENTATION

    def kinematic_values(self) -> dict[str, float]:
        """True value of every named length (a_k candidates) of this arm."""
        return kinematic_parameter_values(self.convention, self.links, self.tool)


def kinematic_parameter_values(convention: str, links: tuple[Link, ...] | list[Link],
                               tool: tuple[float, float, float]) -> dict[str, float]:
    """Named lengths: planar l_i; DH a_i, d_i (revolute joints only); URDF o<i>_x/y/z
    (joint i's origin); tool_x/y/z."""
    values: dict[str, float] = {}
    for i, link in enumerate(links, start=1):
        if convention == "planar":
            values[f"l{i}"] = link.a
        elif convention == "urdf":
            for axis, value in zip("xyz", link.xyz, strict=True):
                values[f"o{i}_{axis}"] = value
        else:
            values[f"a{i}"] = link.a
            if link.joint == "revolute":
                values[f"d{i}"] = link.d
    for axis, value in zip("xyz", tool, strict=True):
        values[f"tool_{axis}"] = value
    return values


# ---------------------------------------------------------------- validation


URDF_KEYS = ("file", "base", "tip")
FROM_URDF = ("convention", "links", "tool", "source")  # what a URDF pointer may not set


def load_spec(path: str | Path) -> RobotSpec:
    """Read and validate a robot spec; raises :class:`SpecError` listing every problem.
    A spec with ``urdf: {file, base, tip}`` takes its links and tool from that URDF."""
    try:
        doc = load_yaml(path, "robot spec")
    except InputError as exc:
        raise SpecError(exc.problems) from None
    if isinstance(doc.data, dict) and "urdf" in doc.data:
        return _from_urdf(doc, Path(path))
    return _checked(doc)


def _from_urdf(doc, path: Path) -> RobotSpec:
    """A spec that points to a URDF: the URDF's chain, this file's other keys."""
    from dataclasses import replace

    from .urdf import spec_text

    chk = Checker(doc)
    top = chk.mapping(doc.data, (), TOP_KEYS)
    ref = chk.mapping(doc.data.get("urdf"), ("urdf",), URDF_KEYS)
    if top is None or ref is None:
        raise SpecError(chk.problems)
    for key in FROM_URDF:
        if key in top:
            chk.error((key,), "comes from the URDF (urdf.file): leave it out here")
    if "file" not in ref:
        chk.error(("urdf", "file"), "required key is missing (the URDF, relative to this "
                                    "file)")
    for key in URDF_KEYS:
        if key in ref and not isinstance(ref[key], str):
            chk.error(("urdf", key), f"expected a file or link name, got {describe(ref[key])}")
    if chk.problems:
        raise SpecError(chk.problems)
    urdf = path.parent / ref["file"]
    keys = {k: v for k, v in top.items() if k not in ("urdf", "kinematics")}
    if "kinematics" in top:
        keys["kinematics"] = top["kinematics"]
    try:
        text = spec_text(urdf, ref.get("base"), ref.get("tip"), keys=keys)
    except InputError as exc:
        raise SpecError(exc.problems) from None
    spec = parse_spec(text, f"{path} with {urdf.name} (read as a spec)")
    return replace(spec, path=str(path))


def parse_spec(text: str, filename: str = "<spec>") -> RobotSpec:
    """Validate spec text (YAML); raises :class:`SpecError`."""
    try:
        doc = parse_yaml(text, filename, "robot spec")
    except InputError as exc:
        raise SpecError(exc.problems) from None
    return _checked(doc)


def _checked(doc) -> RobotSpec:
    chk = Checker(doc)
    spec = _validate(doc.data, chk, doc.text)
    if chk.problems or spec is None:
        raise SpecError(chk.problems or [f"{doc.filename}:1: not a robot spec"])
    return spec


def _header(top: dict, chk: Checker) -> tuple[str | None, str | None]:
    """name (a C identifier) and convention; the required keys."""
    for key in ("name", "convention", "links", "task"):
        if key not in top:
            chk.error((key,), "required key is missing")
    name = top.get("name")
    if "name" in top and not is_robot_name(name):
        chk.error(("name",), f"got {describe(name)}; a robot name is {ROBOT_NAME_RULE}")
        name = None
    convention = chk.choice(top.get("convention"), ("convention",), CONVENTIONS) \
        if "convention" in top else None
    return name, convention


def _gravity(top: dict, chk: Checker, convention: str | None) -> tuple[float, ...]:
    """gravity: -y for a planar arm, -z otherwise, unless given."""
    gravity = (0.0, -9.81, 0.0) if convention == "planar" else (0.0, 0.0, -9.81)
    if "gravity" in top:
        g = chk.vector(top["gravity"], ("gravity",), 3, minimum=-MAX_GRAVITY,
                       maximum=MAX_GRAVITY)
        if g is not None:
            gravity = g
            if convention == "planar" and g[2] != 0.0:
                chk.error(("gravity",), "a planar arm moves in the x-y plane: gravity's z "
                                        "component must be 0")
    return gravity


def _links(top: dict, chk: Checker, convention: str | None) -> list[Link]:
    """links: each link checked (``_validate_link``), names unique."""
    links: list[Link] = []
    raw_links = top.get("links")
    if "links" not in top:
        return links
    if not isinstance(raw_links, list) or not raw_links:
        chk.error(("links",), f"expected a non-empty list of links, got "
                              f"{describe(raw_links)}")
    elif len(raw_links) > MAX_LINKS:
        chk.error(("links",), f"{len(raw_links)} links: this version derives arms of at "
                              f"most {MAX_LINKS} joints (the symbolic model grows too "
                              "large beyond that)")
    elif convention is not None:
        for i, raw in enumerate(raw_links):
            link = _validate_link(raw, ("links", i), i, convention, chk)
            if link is not None:
                links.append(link)
        names = [lk.name for lk in links]
        for i, nm in enumerate(names):
            if nm in names[:i]:
                chk.error(("links", i, "name"), f"link name '{nm}' is used twice")
    return links


def _tool(top: dict, chk: Checker, convention: str | None
          ) -> tuple[tuple[float, ...], tuple[Angle, ...]]:
    """tool.offset: the tool point in the last link's frame; tool.rpy: the tool frame's
    rotation from the last link's (roll, pitch, yaw about the fixed x, y, z)."""
    tool = (0.0, 0.0, 0.0)
    zero = Angle(0.0, "0")
    rpy: tuple[Angle, ...] = (zero,) * 3
    if "tool" in top:
        raw_tool = chk.mapping(top["tool"], ("tool",), ("offset", "rpy"))
        if raw_tool is not None and "offset" in raw_tool:
            t = chk.vector(raw_tool["offset"], ("tool", "offset"), 3, minimum=-MAX_LENGTH,
                           maximum=MAX_LENGTH)
            if t is not None:
                tool = t
                if convention == "planar" and t[2] != 0.0:
                    chk.error(("tool", "offset"), "a planar arm's tool offset must have z = 0")
        if raw_tool is not None and "rpy" in raw_tool:
            raw = raw_tool["rpy"]
            if not isinstance(raw, list) or len(raw) != 3:
                chk.error(("tool", "rpy"), f"expected [roll, pitch, yaw], got {describe(raw)}")
            else:
                got = [chk.angle(a, ("tool", "rpy", i)) for i, a in enumerate(raw)]
                if all(a is not None for a in got):
                    rpy = tuple(got)  # type: ignore[assignment]
                if convention == "planar" and any(a is not None and a.value for a in got):
                    chk.error(("tool", "rpy"), "a planar arm's tool frame is its last link's "
                                               "(its angle is the task's phi)")
    return tool, rpy


def _payload(top: dict, chk: Checker) -> tuple | None:
    """payload: (mass, position or ("tip",)), placed once the links are known."""
    if "payload" not in top:
        return None
    raw_p = chk.mapping(top["payload"], ("payload",), ("mass", "position"))
    if raw_p is None:
        return None
    mass = chk.number(raw_p.get("mass"), ("payload", "mass"), minimum=0.0, maximum=MAX_MASS)
    pos_raw = raw_p.get("position", "tip")
    if pos_raw == "tip":
        pos = ("tip",)
    else:
        pos = chk.vector(pos_raw, ("payload", "position"), 3, minimum=-MAX_LENGTH,
                         maximum=MAX_LENGTH)
        if pos is None and not isinstance(pos_raw, list):
            chk.error(("payload", "position"), "or the word 'tip' (the tool point)")
    return (mass, pos) if mass is not None and pos is not None else None


def _task(top: dict, chk: Checker, convention: str | None, links: list[Link]
          ) -> tuple[str, ...]:
    """task: coordinates from the convention's words (contract.task), each once, the
    orientation's three together and last, no more than the joints."""
    if "task" not in top or convention is None:
        return ()
    allowed = PLANAR_TASK if convention == "planar" else SPATIAL_TASK
    raw_task, raw_links = top["task"], top.get("links")
    if not isinstance(raw_task, list) or not raw_task:
        chk.error(("task",), f"expected a list of task coordinates from "
                             f"{', '.join(allowed)}, got {describe(raw_task)}")
        return ()
    task: tuple[str, ...] = ()
    good = [chk.choice(t, ("task", i), allowed) for i, t in enumerate(raw_task)]
    if all(isinstance(t, str) for t in raw_task) and len(set(raw_task)) != len(raw_task):
        chk.error(("task",), "a task coordinate is listed twice")
    if all(g is not None for g in good):
        task = tuple(good)  # type: ignore[arg-type]
        rot = [t for t in task if t in ORIENTATION]
        if rot and tuple(task[-3:]) != ORIENTATION:
            chk.error(("task",), "the orientation is one rotation vector: list rx, ry, "
                                 "rz together, in this order, after the position "
                                 "coordinates (e.g. [x, y, z, rx, ry, rz])")
            task = ()
    if links and len(raw_task) > len(raw_links):
        chk.error(("task",), f"{len(raw_task)} task coordinates but only "
                             f"{len(raw_links)} joints: the task Jacobian would be rank "
                             "deficient")
    return task


def _uncertain(top: dict, chk: Checker, known: dict, links: list[Link]) -> tuple[str, ...]:
    """kinematics.uncertain: the lengths the controller estimates (a_k), each known."""
    if "kinematics" not in top:
        return ()
    raw_k = chk.mapping(top["kinematics"], ("kinematics",), ("uncertain",))
    if raw_k is None or "uncertain" not in raw_k:
        return ()
    raw_u = raw_k["uncertain"]
    if not isinstance(raw_u, list):
        chk.error(("kinematics", "uncertain"), f"expected a list of kinematic parameter "
                                               f"names, got {describe(raw_u)}")
        return ()
    if not (known and len(links) == len(top.get("links") or ())):
        return ()
    for i, nm in enumerate(raw_u):
        if not isinstance(nm, str) or nm not in known:
            chk.error(("kinematics", "uncertain", i),
                      f"unknown kinematic parameter {describe(nm)} (allowed: "
                      f"{', '.join(known)})")
        elif nm in raw_u[:i]:
            chk.error(("kinematics", "uncertain", i), f"'{nm}' is listed twice")
    return tuple(u for u in raw_u if isinstance(u, str))


def _validate(data: Any, chk: Checker, text: str) -> RobotSpec | None:
    """The spec of a loaded document, one section at a time; None with every problem
    reported to ``chk``."""
    top = chk.mapping(data, (), TOP_KEYS)
    if top is None:
        return None
    name, convention = _header(top, chk)
    gravity = _gravity(top, chk, convention)
    links = _links(top, chk, convention)
    tool, tool_rpy = _tool(top, chk, convention)
    payload = _payload(top, chk)
    task = _task(top, chk, convention, links)
    known = kinematic_parameter_values(convention, links, tool) if convention and links else {}
    uncertain = _uncertain(top, chk, known, links)
    description = chk.text(top.get("description"), ("description",))
    source = chk.text(top.get("source"), ("source",))

    if chk.problems or name is None or convention is None:
        return None

    if payload is not None:
        mass, pos = payload
        if pos == ("tip",):
            last = links[-1]
            tip = (last.a, 0.0, 0.0) if convention == "planar" else (0.0, 0.0, 0.0)
            pos = tuple(t + o for t, o in zip(tip, tool, strict=True))
        payload = Payload(mass=mass, position=pos)  # type: ignore[arg-type]

    return RobotSpec(
        name=name,
        description=description,
        source=source,
        convention=convention,
        gravity=gravity,  # type: ignore[arg-type]
        links=tuple(links),
        tool=tool,  # type: ignore[arg-type]
        tool_rpy=tool_rpy,  # type: ignore[arg-type]
        payload=payload,
        task=task,
        uncertain=uncertain,
        path=chk.filename,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
        text=text,
        kinematic_names=tuple(known),
    )


def _validate_link(raw: Any, path: tuple, index: int, convention: str,
                   chk: Checker) -> Link | None:
    link = chk.mapping(raw, path, LINK_KEYS[convention])
    if link is None:
        return None
    before = len(chk.problems)
    for key in ("joint", "mass"):
        if key not in link:
            chk.error(path + (key,), "required key is missing")
    joint = chk.choice(link.get("joint"), path + ("joint",), JOINT_TYPES) \
        if "joint" in link else None
    name = link.get("name", f"link{index + 1}")
    if not is_identifier(name):
        chk.error(path + ("name",), f"got {describe(name)}; must be an identifier")
    joint_name = chk.text(link.get("joint_name"), path + ("joint_name",), max_length=128) \
        if "joint_name" in link else None
    mass = chk.number(link.get("mass"), path + ("mass",), minimum=0.0, maximum=MAX_MASS) \
        if "mass" in link else None

    zero = Angle(0.0, "0")
    if convention == "planar":
        if "length" not in link:
            chk.error(path + ("length",), "required key is missing (the link length in m)")
        a = chk.number(link.get("length"), path + ("length",), minimum=0.0,
                       maximum=MAX_LENGTH) if "length" in link else None
        alpha, d = zero, 0.0
        offset_val: float | None = 0.0
        theta: Angle | None = zero
        if joint == "revolute":
            theta = chk.angle(link.get("offset", 0.0), path + ("offset",))
        else:
            offset_val = chk.number(link.get("offset", 0.0), path + ("offset",),
                                    minimum=-MAX_LENGTH, maximum=MAX_LENGTH)
    elif convention == "urdf":
        a, alpha, d, theta, offset_val = 0.0, zero, 0.0, zero, 0.0
    else:
        a = chk.number(link.get("a", 0.0), path + ("a",), minimum=-MAX_LENGTH,
                       maximum=MAX_LENGTH)
        alpha = chk.angle(link.get("alpha", 0.0), path + ("alpha",))
        d = chk.number(link.get("d", 0.0), path + ("d",), minimum=-MAX_LENGTH,
                       maximum=MAX_LENGTH)
        theta = chk.angle(link.get("theta", 0.0), path + ("theta",))
        offset_val = d if joint == "prismatic" else 0.0

    com = (0.0, 0.0, 0.0)
    if "com" in link:
        c = chk.vector(link["com"], path + ("com",), 3, minimum=-MAX_LENGTH,
                       maximum=MAX_LENGTH)
        com = c if c is not None else com
    elif convention == "planar" and a is not None:
        com = (a / 2.0, 0.0, 0.0)

    inertia = _validate_inertia(link.get("inertia", "point"), path + ("inertia",), convention,
                                mass, a, chk)
    viscous = coulomb = width = 0.0
    torque_offset = None
    if "friction" in link:
        fr = chk.mapping(link["friction"], path + ("friction",), FRICTION_KEYS)
        if fr is not None:
            viscous = chk.number(fr.get("viscous", 0.0), path + ("friction", "viscous"),
                                 minimum=0.0) or 0.0
            coulomb = chk.number(fr.get("coulomb", 0.0), path + ("friction", "coulomb"),
                                 minimum=0.0) or 0.0
            width = chk.number(fr.get("coulomb_width", 0.0),
                               path + ("friction", "coulomb_width"), minimum=0.0,
                               maximum=MAX_WIDTH) or 0.0
            if "offset" in fr:
                torque_offset = chk.number(fr["offset"], path + ("friction", "offset"),
                                           minimum=-MAX_OFFSET, maximum=MAX_OFFSET)
    limits = _validate_limits(link.get("limits", {}), path + ("limits",), chk)
    xyz, rpy, axis = (0.0, 0.0, 0.0), (zero,) * 3, (0.0, 0.0, 1.0)
    if convention == "urdf":
        xyz, rpy = _validate_origin(link.get("origin", {}), path + ("origin",), chk)
        axis = _validate_axis(link.get("axis", [0, 0, 1]), path + ("axis",), chk)

    if len(chk.problems) > before or None in (joint, mass, a, alpha, d, theta, offset_val,
                                               inertia, limits):
        return None
    return Link(name=name, joint=joint, a=a, alpha=alpha, d=d, theta=theta,  # type: ignore
                offset=offset_val, mass=mass, com=com, inertia=inertia,  # type: ignore
                viscous=viscous, coulomb=coulomb, limits=limits,  # type: ignore[arg-type]
                xyz=xyz, rpy=rpy, axis=axis,  # type: ignore[arg-type]
                joint_name=joint_name or None, torque_offset=torque_offset,
                coulomb_width=width)


def _validate_origin(raw: Any, path: tuple, chk: Checker):
    """A URDF joint origin: xyz (m) and rpy (roll, pitch, yaw about the fixed x, y, z)."""
    zero = Angle(0.0, "0")
    origin = chk.mapping(raw, path, ORIGIN_KEYS)
    if origin is None:
        return (0.0, 0.0, 0.0), (zero,) * 3
    xyz = chk.vector(origin.get("xyz", [0, 0, 0]), path + ("xyz",), 3, minimum=-MAX_LENGTH,
                     maximum=MAX_LENGTH) or (0.0, 0.0, 0.0)
    raw_rpy = origin.get("rpy", [0, 0, 0])
    if not isinstance(raw_rpy, list) or len(raw_rpy) != 3:
        chk.error(path + ("rpy",), f"expected a list of 3 angles, got {describe(raw_rpy)}")
        return xyz, (zero,) * 3
    rpy = tuple(chk.angle(v, path + ("rpy", i)) for i, v in enumerate(raw_rpy))
    return xyz, tuple(a if a is not None else zero for a in rpy)


def _validate_axis(raw: Any, path: tuple, chk: Checker):
    """A joint axis: a unit 3-vector (within 1e-6), in the joint's frame."""
    axis = chk.vector(raw, path, 3, minimum=-1.0, maximum=1.0)
    if axis is None:
        return (0.0, 0.0, 1.0)
    norm = float(np.linalg.norm(axis))
    if abs(norm - 1.0) > 1e-6:
        chk.error(path, f"must be a unit vector (its length is {norm:.6g})")
        return (0.0, 0.0, 1.0)
    return axis


def _validate_inertia(raw: Any, path: tuple, convention: str, mass: float | None,
                      length: float | None, chk: Checker):
    """Inertia about the COM in the link frame: 'point', 'rod' (planar) or six components."""
    if raw == "point":
        return ((0.0,) * 3,) * 3
    if raw == "rod":
        if convention != "planar":
            chk.error(path, "'rod' is only defined for planar links (a slender rod along the "
                            "link's x axis); give xx, yy, zz, xy, xz, yz instead")
            return None
        if mass is None or length is None:
            return None
        i_rod = mass * length**2 / 12.0
        return ((0.0, 0.0, 0.0), (0.0, i_rod, 0.0), (0.0, 0.0, i_rod))
    comp = chk.mapping(raw, path, INERTIA_KEYS)
    if comp is None:
        chk.error(path, "or one of the words 'point', 'rod'")
        return None
    vals = {}
    for key in INERTIA_KEYS:
        vals[key] = chk.number(comp.get(key, 0.0), path + (key,), minimum=-MAX_INERTIA,
                               maximum=MAX_INERTIA)
    if None in vals.values():
        return None
    tensor = ((vals["xx"], vals["xy"], vals["xz"]),
              (vals["xy"], vals["yy"], vals["yz"]),
              (vals["xz"], vals["yz"], vals["zz"]))
    eig = np.linalg.eigvalsh(np.array(tensor))
    scale = max(1e-300, float(np.max(np.abs(eig))))
    if eig[0] < -1e-12 * scale:
        chk.error(path, f"not positive semi-definite (principal moments {eig[0]:.4g}, "
                        f"{eig[1]:.4g}, {eig[2]:.4g}); a rigid body's principal moments "
                        "are >= 0")
        return None
    if eig[0] + eig[1] < eig[2] - 1e-9 * scale:
        chk.error(path, f"violates the triangle inequality: principal moments {eig[0]:.4g} + "
                        f"{eig[1]:.4g} < {eig[2]:.4g}; no mass distribution has this inertia")
        return None
    return tensor


def _validate_limits(raw: Any, path: tuple, chk: Checker) -> Limits | None:
    lim = chk.mapping(raw, path, ("position", "velocity", "torque"))
    if lim is None:
        return None
    position = None
    if "position" in lim:
        p = chk.vector(lim["position"], path + ("position",), 2)
        if p is not None:
            if p[0] >= p[1]:
                chk.error(path + ("position",), f"lower limit {p[0]:g} must be below upper "
                                                f"limit {p[1]:g}")
            else:
                position = (p[0], p[1])
    velocity = chk.number(lim["velocity"], path + ("velocity",), minimum=0.0, strict=True) \
        if "velocity" in lim else None
    torque = chk.number(lim["torque"], path + ("torque",), minimum=0.0, strict=True) \
        if "torque" in lim else None
    return Limits(position=position, velocity=velocity, torque=torque)
