"""URDF in: against independent truths.

- A planar arm written as a URDF gives the same M, G and FK as the same arm in the
  planar convention (two frame conventions, one arm).
- A spatial arm with rotated origins, tilted and negative axes, a prismatic joint on
  an oblique axis, a massive link on a fixed joint mid-chain and a sensor hanging off
  a link: FK against a direct numpy walk of the URDF tree, M against the kinetic
  energy of every URDF body (finite differences of their poses), G against the
  gradient of their potential energy.
- The YAML that codegen reads from a URDF (--spec-out) gives the same package byte for
  byte as the URDF.
- Hostile URDF files: a clear message and exit 2, never a traceback; fuzzed text is
  either read or refused with an InputError.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import planar_spec_text
from hypothesis import given, settings
from hypothesis import strategies as st

from contract.located import InputError
from generator.cli import main as codegen
from generator.numeric.kernels import casadi_functions
from generator.robot_model import build_model
from generator.spec import SpecError, load_spec, parse_spec
from generator.spec.urdf import angle_text, spec_text
from generator.verify.check import evaluate


def _inertial(m, com, ixx, iyy, izz, ixy=0.0, ixz=0.0, iyz=0.0, rpy="0 0 0"):
    return (f'<inertial><origin xyz="{com}" rpy="{rpy}"/><mass value="{m}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="{ixz}" '
            f'iyz="{iyz}"/></inertial>')


def _joint(name, kind, parent, child, xyz="0 0 0", rpy="0 0 0", axis="0 0 1", extra=""):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/>'
            f'<axis xyz="{axis}"/>{extra}</joint>')


def planar_urdf(joints: str, lengths, masses) -> str:
    """The arm of conftest.planar_spec_text as a URDF: joint i at (l_{i-1}, 0, 0) about
    (or along) its link's axis, a rod's inertial, the tip at the last link's end."""
    parts = ['<robot name="arm">', '<link name="base"/>']
    prev = "base"
    for i, (j, l, m) in enumerate(zip(joints, lengths, masses, strict=True), start=1):
        rod = m * l * l / 12
        parts.append(f'<link name="l{i}">{_inertial(m, f"{l / 2} 0 0", 0, rod, rod)}</link>')
        x = lengths[i - 2] if i > 1 else 0.0
        parts.append(_joint(f"j{i}", "revolute" if j == "R" else "prismatic", prev, f"l{i}",
                            xyz=f"{x} 0 0", axis="0 0 1" if j == "R" else "1 0 0",
                            extra='<limit lower="-3" upper="3" effort="5" velocity="2"/>'))
        prev = f"l{i}"
    parts.append('<link name="tip"/>')
    parts.append(_joint("tip_joint", "fixed", prev, "tip", xyz=f"{lengths[-1]} 0 0"))
    return "\n".join(parts + ["</robot>"])


def _kernels(text: str):
    return casadi_functions(build_model(parse_spec(text)))


def test_a_planar_arm_as_urdf_is_the_planar_arm(tmp_path):
    lengths, masses = [0.3, 0.25, 0.2], [1.0, 0.8, 0.5]
    path = tmp_path / "arm.urdf"
    path.write_text(planar_urdf("RPR", lengths, masses))
    text = spec_text(path, task=["x", "y"], extra="gravity: [0.0, -9.81, 0.0]")
    ours = _kernels(text)
    ref = _kernels(planar_spec_text("RPR", lengths, masses, uncertain=False))
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1, 1, 3)
        np.testing.assert_allclose(evaluate(ours["mass"], q)[0], evaluate(ref["mass"], q)[0],
                                   atol=1e-12)
        np.testing.assert_allclose(evaluate(ours["gravity"], q)[0],
                                   evaluate(ref["gravity"], q)[0], atol=1e-12)
        np.testing.assert_allclose(evaluate(ours["fk_true"], q)[0].ravel()[:2],
                                   evaluate(ref["fk_true"], q)[0].ravel()[:2], atol=1e-14)


# --------------------------------------------------------------------------- spatial

SPATIAL = "\n".join([
    '<robot name="twisty">',
    '<link name="world"/>',
    '<link name="base">' + _inertial(5.0, "0 0 0.05", 0.1, 0.1, 0.1) + "</link>",
    _joint("mount", "fixed", "world", "base", xyz="0.1 0 0.2", rpy="0 0 0.3"),
    '<link name="a">' + _inertial(2.0, "0.02 0.01 0.15", 0.05, 0.04, 0.02, 0.001, -0.002,
                                  0.003, rpy="0.1 0.2 0.3") + "</link>",
    _joint("j1", "revolute", "base", "a", xyz="0 0 0.1", axis="0 0 1",
           extra='<limit lower="-3" upper="3" effort="50" velocity="2"/>'
                 '<dynamics damping="0.5" friction="0.1"/>'),
    '<link name="b">' + _inertial(1.5, "0.2 0 0", 0.01, 0.03, 0.03) + "</link>",
    _joint("j2", "revolute", "a", "b", xyz="0 0.05 0.3", rpy="1.5707963267948966 0 0",
           axis="0 -1 0", extra='<limit lower="-2" upper="2" effort="30" velocity="2"/>'),
    # a heavy block rigidly on b, then the next joint from it
    '<link name="block">' + _inertial(0.7, "0.05 0.02 0", 0.002, 0.003, 0.004) + "</link>",
    _joint("weld", "fixed", "b", "block", xyz="0.4 0 0", rpy="0 0.4 0"),
    '<link name="c">' + _inertial(0.6, "0 0 0.05", 0.004, 0.004, 0.001) + "</link>",
    _joint("j3", "prismatic", "block", "c", xyz="0.05 0 0", axis="0 0.6 0.8",
           extra='<limit lower="-0.1" upper="0.2" effort="100" velocity="0.5"/>'),
    '<link name="d">' + _inertial(0.4, "0.03 0 0.02", 0.001, 0.002, 0.0015) + "</link>",
    _joint("j4", "continuous", "c", "d", xyz="0 0.1 0.05", rpy="0 0 -0.7",
           axis="0.48 0 0.8775"),
    # a camera hanging off d, and the tool frame
    '<link name="camera">' + _inertial(0.2, "0 0 0.01", 1e-4, 1e-4, 1e-4) + "</link>",
    _joint("cam_mount", "fixed", "d", "camera", xyz="0.02 0.03 0", rpy="0.5 0 0"),
    '<link name="tool"/>',
    _joint("tool_mount", "fixed", "d", "tool", xyz="0 0 0.12", rpy="0 1.5707963 0"),
    "</robot>"])


def _rpy(r, p, y):
    cr, sr, cp, sp_, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return (np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
            @ np.array([[cp, 0, sp_], [0, 1, 0], [-sp_, 0, cp]])
            @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))


def _about(axis, t):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def urdf_world(text: str, base: str, q: np.ndarray) -> dict:
    """Pose (R, p) in the base frame of every link below ``base``, walking the URDF tree
    directly (moving joints take q in document order), and every inertial."""
    root = ET.fromstring(text)
    joints = root.findall("joint")
    moving = [j for j in joints if j.get("type") != "fixed"]
    poses = {base: (np.eye(3), np.zeros(3))}
    frontier = [base]
    while frontier:
        parent = frontier.pop()
        for j in joints:
            if j.find("parent").get("link") != parent:
                continue
            o = j.find("origin")
            xyz = np.array([float(v) for v in o.get("xyz").split()])
            R0, p0 = poses[parent]
            R, p = R0 @ _rpy(*[float(v) for v in o.get("rpy").split()]), p0 + R0 @ xyz
            if j.get("type") != "fixed":
                axis = [float(v) for v in j.find("axis").get("xyz").split()]
                qi = q[moving.index(j)]
                if j.get("type") == "prismatic":
                    p = p + R @ (np.asarray(axis) / np.linalg.norm(axis) * qi)
                else:
                    R = R @ _about(axis, qi)
            child = j.find("child").get("link")
            poses[child] = (R, p)
            frontier.append(child)
    bodies = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None or link.get("name") not in poses:
            continue
        o = inertial.find("origin")
        I = inertial.find("inertia")
        Ri = _rpy(*[float(v) for v in o.get("rpy").split()])
        tensor = np.array([[float(I.get("ixx")), float(I.get("ixy")), float(I.get("ixz"))],
                           [float(I.get("ixy")), float(I.get("iyy")), float(I.get("iyz"))],
                           [float(I.get("ixz")), float(I.get("iyz")), float(I.get("izz"))]])
        bodies[link.get("name")] = (float(inertial.find("mass").get("value")),
                                    np.array([float(v) for v in o.get("xyz").split()]),
                                    Ri @ tensor @ Ri.T)
    return {"poses": poses, "bodies": bodies}


def _energy(text, base, q, q_dot, g, eps=1e-6):
    """Kinetic (central differences of every body's pose) and potential energy."""
    plus, minus = urdf_world(text, base, q + eps * q_dot), urdf_world(text, base,
                                                                     q - eps * q_dot)
    now = urdf_world(text, base, q)
    T = V = 0.0
    for name, (m, com, I) in now["bodies"].items():
        if name == base:
            continue  # fixed to the base: no motion
        R, p = now["poses"][name]
        (Rp, pp), (Rm, pm) = plus["poses"][name], minus["poses"][name]
        v = ((pp + Rp @ com) - (pm + Rm @ com)) / (2 * eps)
        W = (Rp - Rm) / (2 * eps) @ R.T
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        T += 0.5 * m * v @ v + 0.5 * w @ (R @ I @ R.T) @ w
        V -= m * g @ (p + R @ com)
    return T, V


@pytest.fixture(scope="module")
def twisty(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "twisty.urdf"
    path.write_text(SPATIAL)
    text = spec_text(path, "base", "tool")
    return text, _kernels(text)


def test_spatial_fk_m_and_g_against_a_direct_walk_of_the_urdf(twisty):
    text, k = twisty
    g = np.array([0.0, 0.0, -9.81])
    rng = np.random.default_rng(7)
    for _ in range(4):
        q = rng.uniform(-1, 1, 4)
        world = urdf_world(SPATIAL, "base", q)
        R, p = world["poses"]["tool"]
        np.testing.assert_allclose(evaluate(k["fk_true"], q)[0].ravel(), p, atol=1e-12)
        M = evaluate(k["mass"], q)[0]
        for _ in range(3):
            q_dot = rng.uniform(-1, 1, 4)
            T, _ = _energy(SPATIAL, "base", q, q_dot, g)
            assert abs(0.5 * q_dot @ M @ q_dot - T) < 1e-8 * max(1.0, T)
        G = evaluate(k["gravity"], q)[0].ravel()
        eps = 1e-6
        for i in range(4):
            dq = np.zeros(4)
            dq[i] = eps
            dV = (_energy(SPATIAL, "base", q + dq, np.zeros(4), g)[1]
                  - _energy(SPATIAL, "base", q - dq, np.zeros(4), g)[1]) / (2 * eps)
            assert abs(G[i] - dV) < 1e-7 * max(1.0, abs(dV))


def test_what_the_urdf_reader_takes(twisty):
    spec = parse_spec(twisty[0])
    assert spec.n == 4 and [lk.joint for lk in spec.links] == ["revolute", "revolute",
                                                               "prismatic", "revolute"]
    assert spec.links[0].viscous == 0.5 and spec.links[0].coulomb == 0.1
    assert spec.links[2].limits.position == (-0.1, 0.2)
    assert spec.links[3].limits.position is None  # continuous
    assert spec.links[1].rpy[0].text == "pi/2"  # 1.5707963267948966 snapped
    # the block's mass went into b; the camera's into d; the base's (fixed) nowhere
    assert spec.links[1].mass == pytest.approx(2.2) and spec.links[3].mass == pytest.approx(0.6)
    assert spec.tool == pytest.approx((0.0, 0.0, 0.12))
    assert angle_text(-math.pi / 2 + 3e-7) == "-pi/2" and angle_text(0.3) == "0.3"


def test_the_yaml_read_from_a_urdf_gives_the_same_package(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(planar_urdf("RR", [0.3, 0.2], [1.0, 0.5]))
    run = CliRunner()
    r1 = run.invoke(codegen, [str(path), "--uncertain", "o2_x,tool_x", "--spec-out",
                              str(tmp_path / "arm.yaml"), "--out", str(tmp_path / "a")])
    assert r1.exit_code == 0, r1.output
    r2 = run.invoke(codegen, [str(tmp_path / "arm.yaml"), "--out", str(tmp_path / "b")])
    assert r2.exit_code == 0, r2.output
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    assert files and files == sorted(p.relative_to(tmp_path / "b")
                                     for p in (tmp_path / "b").rglob("*") if p.is_file())
    for rel in files:  # each names the file it was made from, and nothing else differs
        a, b = ((tmp_path / d / rel).read_bytes().replace(b"arm.urdf", b"arm.yaml")
                for d in ("a", "b"))
        if str(rel) == "manifest.json":  # its files' sha256s: of the files compared here
            a, b = (json.dumps({k: v for k, v in json.loads(x).items() if k != "files"})
                    for x in (a, b))
        assert a == b, rel
    # and it refuses to write the YAML over a file that is there
    r3 = run.invoke(codegen, [str(path), "--spec-out", str(tmp_path / "arm.yaml"), "--out",
                              str(tmp_path / "c")])
    assert r3.exit_code == 2 and "exists" in r3.output and not (tmp_path / "c").exists()


GOOD = planar_urdf("RR", [0.3, 0.2], [1.0, 0.5])
BAD = {
    "doctype": '<?xml version="1.0"?><!DOCTYPE lol [<!ENTITY a "aaaa">]><robot name="x">'
               '&a;</robot>',
    "not xml": "<robot><link name='a'></robot",
    "binary": "\x00\x01\x02garbage",
    "root": '<sdf version="1.6"></sdf>',
    "no moving joint": '<robot name="x"><link name="a"/><link name="b"/>'
                       + _joint("f", "fixed", "a", "b") + "</robot>",
    "floating": GOOD.replace('type="revolute"', 'type="floating"', 1),
    "nan origin": GOOD.replace('xyz="0.3 0 0"', 'xyz="nan 0 0"', 1),
    "huge origin": GOOD.replace('xyz="0.3 0 0"', 'xyz="1e999 0 0"', 1),
    "words": GOOD.replace('xyz="0.3 0 0"', 'xyz="a b c"', 1),
    "zero axis": GOOD.replace('axis xyz="0 0 1"', 'axis xyz="0 0 0"', 1),
    "negative mass": GOOD.replace('mass value="1.0"', 'mass value="-1"', 1),
    "unknown link": GOOD.replace('<child link="l2"/>', '<child link="nowhere"/>', 1),
    "two parents": GOOD.replace("</robot>", _joint("again", "fixed", "base", "l2")
                                + "</robot>"),
    "mimic": GOOD.replace("</joint>", '<mimic joint="j1"/></joint>', 1),
    "duplicate link": GOOD.replace('<link name="tip"/>', '<link name="tip"/><link name="tip"/>'),
    "bad inertia": GOOD.replace('iyy="0.0075"', 'iyy="-5"', 1),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_hostile_urdf_is_refused_with_exit_2(case, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_bytes(BAD[case].encode("utf-8", "surrogateescape"))
    r = CliRunner().invoke(codegen, [str(path), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, (case, r.output)
    assert "Traceback" not in r.output, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), r.output
    assert not (tmp_path / "out").exists()


def test_urdf_options_on_a_yaml_spec_are_refused(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(planar_spec_text("RR", [0.3, 0.2], [1.0, 0.5]))
    r = CliRunner().invoke(codegen, [str(path), "--tip", "x", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "--tip" in r.output


def test_wrong_base_or_tip_names_the_links(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(GOOD)
    for args, needle in ((["--tip", "nope"], "no link 'nope'"),
                         (["--base", "l2", "--tip", "l1"], "not below")):
        r = CliRunner().invoke(codegen, [str(path), *args, "--out", str(tmp_path / "o")])
        assert r.exit_code == 2 and needle in r.output, r.output


@settings(max_examples=150, deadline=None)
@given(st.integers(0, len(GOOD) - 1), st.text(max_size=6), st.integers(0, 8))
def test_damaged_urdf_is_read_or_refused(tmp_path_factory, at, insert, cut):
    text = GOOD[:at] + insert + GOOD[at + cut:]
    path = tmp_path_factory.mktemp("fuzz") / "f.urdf"
    path.write_text(text, errors="surrogateescape")
    try:
        parse_spec(spec_text(path))
    except InputError:
        pass


def test_a_spec_that_points_to_a_urdf(tmp_path):
    (tmp_path / "arm.urdf").write_text(planar_urdf("RR", [0.3, 0.2], [1.0, 0.5]))
    (tmp_path / "arm.yaml").write_text(
        "name: arm2\nurdf: {file: arm.urdf, base: base, tip: tip}\n"
        "payload: {mass: 0.2, position: tip}\ntask: [x, y]\n"
        "kinematics: {uncertain: [o2_x, tool_x]}\n")
    spec = load_spec(tmp_path / "arm.yaml")
    assert spec.name == "arm2" and spec.uncertain == ("o2_x", "tool_x")
    assert spec.payload.mass == 0.2 and spec.payload.position == pytest.approx((0.2, 0, 0))
    assert spec.path == str(tmp_path / "arm.yaml") and "convention: urdf" in spec.text
    # the package carries the expanded spec, which reads back to the same arm
    again = parse_spec(spec.text)
    assert again.links == spec.links and again.tool == spec.tool
    for text, needle in (("urdf: {file: arm.urdf}\nlinks: []\n", "comes from the URDF"),
                         ("urdf: {base: base}\n", "urdf.file: required key"),
                         ("urdf: {file: none.urdf}\n", "none.urdf: no such file"),
                         ("urdf: {file: arm.urdf, tip: 3}\n", "expected a file or link"),
                         ("urdf: {file: arm.urdf, wheels: 2}\n", "unknown key")):
        (tmp_path / "bad.yaml").write_text(text)
        with pytest.raises(SpecError) as exc:
            load_spec(tmp_path / "bad.yaml")
        assert needle in str(exc.value), (text, str(exc.value))
