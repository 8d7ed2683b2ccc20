"""Shared fixtures: models and their CasADi kernels, built once per session."""

from __future__ import annotations

import functools
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from generator.numeric.kernels import casadi_functions
from generator.robot_model import RobotModel, build_model
from generator.spec import load_spec, parse_spec

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p.stem for p in (ROOT / "robots").glob("*.yaml"))


@functools.cache
def model_of(name: str) -> RobotModel:
    return build_model(load_spec(ROOT / "robots" / f"{name}.yaml"))


@functools.cache
def kernels_of(name: str):
    return casadi_functions(model_of(name))


def call(fn, *args) -> list[np.ndarray]:
    """Evaluate a casadi.Function on numpy vectors; dense numpy outputs. A kernel's cs
    input (cos q, sin q) is filled in from q when left out."""
    from generator.verify.check import evaluate

    return evaluate(fn, *args)


def slotine_li_rhs(k: dict, q, q_dot, v, w) -> np.ndarray:
    """M(q) w + C(q, q_dot) v + G(q) + F(v) from the separate M, C, G, F kernels: the
    truth every Y_d a_d is checked against (friction at the reference velocity v,
    docs/controllers.md "Regressor"; with v = q_dot it is the arm's torque)."""
    return (call(k["mass"], q)[0] @ w + call(k["coriolis"], q, q_dot)[0] @ v
            + call(k["gravity"], q)[0].ravel() + call(k["friction"], v)[0].ravel())


@functools.cache
def kernel_list_of(name: str):
    from generator.numeric.kernels import kernel_list

    return kernel_list(model_of(name))


def planar_spec_text(joints: str, lengths, masses, name: str = "arm",
                     friction: float = 0.0, uncertain: bool = True) -> str:
    """A planar arm spec as YAML: 'R'/'P' per joint, rods, gravity along -y."""
    links = []
    for i, (j, l, m) in enumerate(zip(joints, lengths, masses, strict=True), start=1):
        links.append(
            f"  - {{name: l{i}, joint: {'revolute' if j == 'R' else 'prismatic'}, "
            f"length: {l}, mass: {m}, inertia: rod, "
            f"friction: {{viscous: {friction}, coulomb: {friction / 2}}}}}")
    task = "[x, y, phi]" if joints.count("R") >= 1 and len(joints) >= 3 else "[x, y]"
    unc = ", ".join(f"l{i}" for i in range(1, len(joints) + 1)) if uncertain else ""
    return (f"name: {name}\nconvention: planar\ngravity: [0, -9.81, 0]\nlinks:\n"
            + "\n".join(links) + f"\ntask: {task}\nkinematics: {{uncertain: [{unc}]}}\n")


def need_tool(name: str, why: str) -> None:
    """Skip, with the reason shown, when a stand-in toolchain could not be installed (no
    root, no sudo); under CI, which installs them (make toolchains), fail instead."""
    if shutil.which(name) is not None:
        return
    if os.environ.get("CI"):
        pytest.fail(f"{name} missing under CI: `make toolchains` should have installed it")
    pytest.skip(f"{name} not installed ({why}): `make toolchains` installs it as root or "
                "with sudo")


@pytest.fixture(params=SHIPPED)
def robot(request) -> str:
    return request.param


STAND_INS = {  # the 16-bit-int stand-ins for the C28x (docs/target.md)
    "msp430": ["clang", "--target=msp430", "-ffreestanding", "-nostdinc", "-isystem",
               str(ROOT / "tests" / "c" / "include")],
    "avr": ["avr-gcc", "-mmcu=atmega2560"],
}
WARN = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wdouble-promotion", "-Wconversion",
        "-Wfloat-conversion", "-Wsign-conversion", "-Werror", "-c", "-o", os.devnull]


def cross_compile(target: str, src: Path) -> None:
    """Compile ``src`` for a stand-in (skips when it is not installed) under WARN."""
    import subprocess

    cmd = list(STAND_INS[target])
    need_tool(cmd[0], f"the {target} 16-bit-int stand-in for the C28x")
    if target == "msp430":
        res = subprocess.run(["clang", "-print-resource-dir"], capture_output=True, text=True)
        cmd += ["-isystem", res.stdout.strip() + "/include"]
    out = subprocess.run(cmd + WARN + ["-I", str(src.parent), str(src)], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr[:2000]


__all__ = ["model_of", "kernels_of", "call", "planar_spec_text", "parse_spec", "SHIPPED",
           "ur5_pose_package",
           "need_tool"]


def blow_up_scenario(tmp_path: Path) -> Path:
    """The paper scenario with K = 1e6 and no torque limits: the plant's state is NaN
    after the first period (for the divergence paths of the runner)."""
    import re

    text = re.sub(r"  K: \[\[.*?\]\]\n", "  K: 1.0e6\n",
                  (ROOT / "scenarios" / "paper.yaml").read_text(), flags=re.S)
    text = text.replace("position_error: 0.1", "position_error: 1.0e6")
    path = tmp_path / "blow-up.yaml"
    path.write_text(text + "\nplant:\n  torque_limits: [1.0e9, 1.0e9, 1.0e9]\n")
    return path


def example_robot_urdf(rel: str) -> Path:
    """A URDF shipped in PyPI's example-robot-data, by its path under robots/ (skips if
    the package, or that file, is not installed)."""
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data (URDFs on PyPI) is not installed")
    path = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{rel}")))
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {rel}")
    return path


def ur5_urdf() -> Path:
    """The UR5 URDF shipped in PyPI's example-robot-data (skips if it is not installed)."""
    return example_robot_urdf("ur_description/urdf/ur5_robot.urdf")


def ur5_pose_package(tmp_path_factory) -> Path:
    """scenarios/ur5-pose.yaml's arm (the UR5 from its URDF, pose task, o2_y and o3_z
    uncertain, a 0.5 kg tip payload; double and float), generated once per test session
    and shared by the xdist workers (a file lock beside their temporary folders): its
    derivation is 8 s that test_pose and test_cortex_m paid each."""
    import fcntl

    from generator.emit.package_files import render_package, write_package
    from generator.robot_model import build_model
    from generator.spec import parse_spec
    from generator.spec.urdf import spec_text

    urdf = ur5_urdf()
    shared = tmp_path_factory.getbasetemp().parent
    out = shared / "ur5-pose-package"
    with open(shared / "ur5-pose-package.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "manifest.json").is_file():
            spec = parse_spec(spec_text(urdf, "base_link", "tool0", name="ur5",
                                        task=["x", "y", "z", "rx", "ry", "rz"],
                                        uncertain=["o2_y", "o3_z"],
                                        extra="payload: {mass: 0.5, position: tip}"))
            write_package(render_package(build_model(spec), "both"), out)
    return out


def pinocchio_chain(pin, path: Path, base: str, tip: str, snapped: bool = True):
    """Pinocchio's model of the URDF's chain base -> tip: the joints off it (the Panda's
    fingers) locked at zero, as codegen's reader merges their links; checked to hold the
    same joints in the same order. ``snapped``: the URDF read with its near-multiples of
    pi/2 written to the last bit (snapped_urdf), as codegen reads them."""
    from generator.spec.urdf import chain, read_urdf

    names = [lk["urdf_joint"] for lk in chain(read_urdf(path), path, base, tip)["links"]]
    full = pin.buildModelFromXML(snapped_urdf(path.read_text())) if snapped else \
        pin.buildModelFromUrdf(str(path))
    lock = [full.getJointId(nm) for nm in full.names[1:] if nm not in names]
    pm = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    assert list(pm.names[1:]) == names  # the same joints, in the same order
    return pm


# Universal Robots' UR5 DH parameters (a, alpha, d: d1, a2, a3, d4, d5, d6; alpha1 =
# alpha4 = pi/2, alpha5 = -pi/2)
UR5_DH = [(0.0, "pi/2", 0.089159), (-0.425, "0", 0.0), (-0.39225, "0", 0.0),
          (0.0, "pi/2", 0.10915), (0.0, "-pi/2", 0.09465), (0.0, "0", 0.0823)]
RZ_PI = np.diag([-1.0, -1.0, 1.0])  # the URDF's base is the DH base turned by pi about z


def ur5_dh_text(bodies: list[tuple[float, np.ndarray, np.ndarray]], task: str = "[x, y, z]",
                extra: str = "") -> str:
    """A standard-DH spec of the UR5 from the published table and per-link (mass, COM,
    inertia about the COM) in the DH link frames."""
    lines = ["name: ur5dh", "convention: dh", "links:"]
    for i, ((a, alpha, d), (m, c, I)) in enumerate(zip(UR5_DH, bodies, strict=True), start=1):
        I = [[float(x) for x in row] for row in I]  # noqa: N806
        lines.append(
            f"  - {{name: l{i}, joint: revolute, a: {a}, alpha: {alpha}, d: {d}, "
            f"mass: {float(m)!r}, "
            f"com: [{', '.join(repr(float(x)) for x in c)}], inertia: {{xx: {I[0][0]!r}, "
            f"yy: {I[1][1]!r}, zz: {I[2][2]!r}, xy: {I[0][1]!r}, xz: {I[0][2]!r}, "
            f"yz: {I[1][2]!r}}}}}")
    return "\n".join(lines) + f"\ntask: {task}\n{extra}"


def ur5_dh_bodies() -> list[tuple[float, np.ndarray, np.ndarray]]:
    """The URDF's inertials moved into the DH link frames: each link's two frames differ
    by a constant transform, read off the two models' link poses at q = 0 (UR publish
    no inertia tensors, so the DH spec's dynamics come from the URDF)."""
    from generator.spec.urdf import spec_text
    from generator.symbolic.kinematics import derive_kinematics

    def poses(kin) -> list[np.ndarray]:
        zero = {q: 0 for q in kin.q}
        return [np.array(p.subs(zero).evalf(), dtype=float) for p in kin.link_poses]

    urdf_spec = parse_spec(spec_text(ur5_urdf(), "base_link", "tool0"))
    points = [(1.0, np.zeros(3), np.zeros((3, 3)))] * 6
    dh_frames = poses(derive_kinematics(parse_spec(ur5_dh_text(points))))
    base = np.eye(4)
    base[:3, :3] = RZ_PI
    bodies = []
    for lk, Tu, Td in zip(urdf_spec.links, poses(derive_kinematics(urdf_spec)), dh_frames,
                          strict=True):
        X = np.linalg.inv(base @ Td) @ Tu  # URDF link frame in the DH link frame
        R, p = X[:3, :3], X[:3, 3]
        bodies.append((lk.mass, R @ np.array(lk.com) + p, R @ np.array(lk.inertia) @ R.T))
    return bodies


def snapped_urdf(urdf: str) -> str:
    """A URDF's text with every rpy angle within 1e-6 rad of a multiple of pi/2 written
    as that multiple to the last bit, as codegen's reader takes it (docs/spec.md): the
    UR5 writes pi/2 as 1.57079632679, 5e-12 rad off, which Pinocchio would keep."""
    import re

    def snap(match: re.Match) -> str:
        out = []
        for word in match.group(1).split():
            k = round(float(word) / (np.pi / 2))
            out.append(repr(k * (np.pi / 2)) if abs(float(word) - k * np.pi / 2) < 1e-6
                       else word)
        return f'rpy="{" ".join(out)}"'

    return re.sub(r'rpy="([^"]*)"', snap, urdf)


# the PUMA with no gravity compensation and no gains to speak of: it falls onto (or past)
# its joints' limits (tests of joint stops on the numpy and the MuJoCo plant)
FALLING_PUMA = """name: fall
ts: 0.005
duration: 2.0
trajectory: {type: circle, axes: [x, z], center: [0.5, 0.3], radius: 0.01, omega: 1.0,
             hold: {y: 0.1}}
initial_state: {q: [0.0, -0.5, 0.0, 0.0, 0.0, 0.0], q_dot: [0, 0, 0, 0, 0, 0]}
estimates: {a_d: {scale: 0.01}}
gains: {rv: {K: 1.0e-9, Gamma_k: 0, Gamma_d: 0, alpha: 1.0, beta: 1.0}}
stop: {position_error: 100.0}
"""
