"""Shared fixtures: models and their CasADi kernels, built once per session."""

from __future__ import annotations

import functools
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from generator.model import RobotModel, build_model
from generator.numeric.kernels import casadi_functions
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
    """M(q) w + C(q, q_dot) v + G(q) + F(q_dot) from the separate M, C, G, F kernels:
    the truth every Y_d a_d is checked against."""
    return (call(k["mass"], q)[0] @ w + call(k["coriolis"], q, q_dot)[0] @ v
            + call(k["gravity"], q)[0].ravel() + call(k["friction"], q_dot)[0].ravel())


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


__all__ = ["model_of", "kernels_of", "call", "planar_spec_text", "parse_spec", "SHIPPED",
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
