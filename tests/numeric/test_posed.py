"""Arms that no controller can drive in their task space are refused before anything
is written (generator/numeric/posed.py): a task Jacobian of deficient rank at every
pose, a mass matrix singular at every pose. The shipped arms pass."""

from __future__ import annotations

import pytest
from click.testing import CliRunner
from conftest import ROOT, kernels_of, model_of, planar_spec_text

from generator.cli import main as codegen
from generator.numeric.kernels import casadi_functions
from generator.numeric.posed import ill_posed
from generator.robot_model import build_model
from generator.spec import parse_spec

LINK = ("{{name: l{i}, joint: {joint}, a: {a}, alpha: 0, d: 0.1, mass: {m}, "
        "com: [0.0, 0.0, 0.0], inertia: {{xx: {I}, yy: {I}, zz: {I}}}}}")


def _dh(joints: list[tuple[str, float, float, float]], task: str) -> str:
    links = "\n".join("  - " + LINK.format(i=i + 1, joint=j, a=a, m=m, I=inertia)
                      for i, (j, a, m, inertia) in enumerate(joints))
    return (f"name: odd\nconvention: dh\nlinks:\n{links}\ntask: {task}\n")


CASES = {
    # three parallel z joints: the tool moves in a plane, never in z
    "parallel z joints, task x y z": (_dh([("revolute", 0.3, 1.0, 0.01)] * 3, "[x, y, z]"),
                                     "rank 2 < 3"),
    "every length 0": (planar_spec_text("RRR", [0, 0, 0], [1, 1, 1], uncertain=False)
                       .replace("task: [x, y, phi]", "task: [x, y]"), "rank 0 < 2"),
    "one revolute joint, task z": (_dh([("revolute", 0.3, 1.0, 0.01)], "[z]"), "rank 0 < 1"),
    "two parallel prismatic joints, task x z": (
        _dh([("prismatic", 0.0, 1.0, 0.01)] * 2, "[x, z]"), "rank 1 < 2"),
    "every link massless": (_dh([("revolute", 0.3, 0.0, 0.0), ("revolute", 0.2, 0.0, 0.0)],
                                "[x, y]"), "M(q) is singular"),
    "a tip link with a point mass on its axis": (
        _dh([("revolute", 0.3, 1.0, 0.01), ("revolute", 0.0, 1.0, 0.0)], "[x]"),
        "M(q) is singular"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_an_ill_posed_arm_is_refused_and_nothing_is_written(name, tmp_path):
    text, expected = CASES[name]
    problems = ill_posed(build_model(parse_spec(text, "odd.yaml"), regroup=False),
                         casadi_functions(build_model(parse_spec(text, "odd.yaml"),
                                                      regroup=False)))
    assert any(expected in p for p in problems), problems
    if name == "every link massless":  # and the command line says so, exit 2
        spec = tmp_path / "odd.yaml"
        spec.write_text(text)
        r = CliRunner().invoke(codegen, [str(spec), "--out", str(tmp_path / "out")])
        assert r.exit_code == 2 and "not well posed" in r.output, r.output
        assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("robot", ["planar3", "puma560", "scara4"])
def test_the_shipped_arms_are_well_posed(robot):
    assert ill_posed(model_of(robot), kernels_of(robot)) == []
    assert ROOT.is_dir()
