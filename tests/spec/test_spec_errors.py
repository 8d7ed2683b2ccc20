"""Every class of spec mistake: a located message (file:line: key.path: ...) and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from generator.cli import main

GOOD = Path(__file__).resolve().parents[2] / "robots" / "planar3.yaml"

CASES = [  # (what to replace, replacement, expected fragment of the message)
    ("convention: planar", "convention: polar", "convention: got 'polar' (allowed: planar, dh, mdh, urdf)"),
    ("    joint: revolute\n    length: 0.09", "    joint: hinge\n    length: 0.09",
     "links[0].joint: got 'hinge' (allowed: revolute, prismatic)"),
    ("    mass: 0.15", "    mass: -0.15", "links[0].mass: must be >= 0, got -0.15"),
    ("    mass: 0.15", "    mass: heavy", "links[0].mass: expected a number, got 'heavy'"),
    ("    length: 0.063", "    lenght: 0.063", "links[1].lenght: unknown key 'lenght'"),
    ("name: planar3", "name: 3arm", "name: got '3arm'; a robot name is a letter, then"),
    ("    length: 0.063", "    length: 1.0e-300", "links[1].length: 1e-300 is too small to be a quantity"),
    ("    mass: 0.15", "    mass: 1.0e-300", "links[0].mass: 1e-300 is too small to be a quantity"),
    ("    inertia: rod\n    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}\n  - name: link2",
     "    inertia: {xx: 1.0, yy: 0.1, zz: 0.1}\n    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}\n  - name: link2",
     "links[0].inertia: violates the triangle inequality"),
    ("    inertia: rod\n    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}\n  - name: link2",
     "    inertia: {xx: 1.0, yy: 1.0, zz: 1.0, xy: 2.0}\n    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}\n  - name: link2",
     "links[0].inertia: not positive semi-definite"),
    ("limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}\n  - name: link2",
     "limits: {position: [1.0, -1.0], velocity: 20.0, torque: 2.0}\n  - name: link2",
     "links[0].limits.position: lower limit 1 must be below upper limit -1"),
    ("task: [x, y, phi]", "task: [x, y, z]", "task[2]: got 'z' (allowed: x, y, phi)"),
    ("uncertain: [l1, l2, l3]", "uncertain: [l1, l4]", "kinematics.uncertain[1]: unknown kinematic parameter 'l4' (allowed: l1, l2, l3"),
    ("gravity: [0.0, -9.81, 0.0]", "gravity: [0.0, -9.81, 1.0]", "gravity: a planar arm moves in the x-y plane"),
    ("gravity: [0.0, -9.81, 0.0]", "gravity: [0.0, -9.81]", "gravity: expected a list of 3 numbers, got a list of 2"),
    ("task: [x, y, phi]", "task: [x, y, phi]\ntask: [x, y]", "task: key given twice"),
    ("payload: {mass: 0.10, position: tip}", "payload: {mass: 0.10, position: [1, 2]}", "payload.position: expected a list of 3 numbers"),
    ("payload: {mass: 0.10, position: tip}", "payload: {mass: 0.10, position: tip, colour: red}",
     "payload.colour: unknown key 'colour' (allowed: mass, position)"),
    ("convention: planar\n", "", "convention: required key is missing"),
    ("task: [x, y, phi]", "task: [x, y, phi", "not valid YAML"),
]


@pytest.mark.parametrize("old,new,expected", CASES, ids=[c[2][:40] for c in CASES])
def test_bad_spec_gives_located_message_and_exit_2(tmp_path, old, new, expected):
    text = GOOD.read_text()
    assert old in text, "test case does not apply to the shipped spec"
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(old, new, 1))
    out = tmp_path / "out"
    result = CliRunner().invoke(main, [str(bad), "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert expected in result.output
    assert f"{bad}:" in result.output  # located: file and line
    line = result.output.split(f"{bad}:", 1)[1].split(":", 1)[0]
    assert line.isdigit()
    assert "Traceback" not in result.output
    assert not out.exists()  # nothing written


def test_error_points_at_the_right_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.read_text().replace("    mass: 0.10", "    mass: -1", 1))
    result = CliRunner().invoke(main, [str(bad)])
    lineno = next(i for i, line in enumerate(bad.read_text().splitlines(), 1)
                  if "mass: -1" in line)
    assert f"{bad}:{lineno}: links[1].mass" in result.output


def test_all_problems_reported_at_once(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.read_text().replace("mass: 0.15", "mass: -1").replace(
        "task: [x, y, phi]", "task: [x, q]"))
    result = CliRunner().invoke(main, [str(bad)])
    assert result.exit_code == 2
    assert "links[0].mass" in result.output and "task[1]" in result.output


def test_missing_file_is_a_clear_error(tmp_path):
    result = CliRunner().invoke(main, [str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2
    assert "no such file" in result.output


# Inputs that once escaped the located error (a bare exception, or a crash later on)
ESCAPES = [
    ("name: planar3", "name:", "name: got nothing; a robot name is"),
    ("name: planar3", 'name: "planar3\\n"', "name: got 'planar3\\n'; a robot name is"),
    ("    mass: 0.15", "    mass: 1e400", "links[0].mass: expected a finite number"),
    ("    mass: 0.15", "    mass: " + "9" * 400, "links[0].mass: expected a finite number"),
    ("    mass: 0.15", "    mass: 1e308", "links[0].mass: must be <= 100000, got 1e+308"),
    ("    length: 0.09", "    length: 1e300", "links[0].length: must be <= 100, got 1e+300"),
    ("task: [x, y, phi]", "task: [[x], y, phi]", "task[0]: got a list of 1 (allowed: x, y, phi)"),
    ("uncertain: [l1, l2, l3]", "uncertain: [[l1], l2, l3]", "kinematics.uncertain[0]: unknown kinematic parameter a list of 1"),
    ("    joint: revolute\n    length: 0.09", "    joint: revolute\n    length: 0.09\n    \"x\\ty\": 1", "links[0]: key 'x\\ty' contains a control character"),
    ("description: Three-link", "description: \"Three\\x07link\"\ndesc2: x", "description: contains a control character"),
    ("    inertia: rod\n    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}\n  - name: link2",
     "    inertia: rod\n    limits: {position: [-3.1416, 3.1416], velocity: 20.0, torque: 2.0}\n    offset: 2pie\n  - name: link2",
     "links[0].offset: expected an angle"),
]


@pytest.mark.parametrize("old,new,expected", ESCAPES, ids=[c[2][:40] for c in ESCAPES])
def test_inputs_that_once_escaped_are_located(tmp_path, old, new, expected):
    test_bad_spec_gives_located_message_and_exit_2(tmp_path, old, new, expected)


@pytest.mark.parametrize("text,expected", [
    ("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi",
                                                                     strict=True)),
     "values once aliases are expanded"),
    ("name: " + "[" * 200 + "]" * 200 + "\n", "nested more than 32 deep"),
    ("name: x\n" + "# padding\n" * 200_000, "too large"),
])
def test_alias_bombs_deep_nesting_and_huge_files_are_refused(tmp_path, text, expected):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    result = CliRunner().invoke(main, [str(bad), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert expected in result.output and "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


def test_angle_grammar_is_one(tmp_path):
    """'2pi', '+pi', '2*pi' and '360deg' mean the same wherever an angle is read."""
    import math

    from contract.located import parse_angle
    for text in ("2pi", "2*pi", "+2*pi", "360deg", "+360deg"):
        assert math.isclose(parse_angle(text).value, 2 * math.pi), text
    for text in ("pi/0", "2pie", "pi pi", "--pi", "deg", "1e400deg", "pi/2\n\nx"):
        assert parse_angle(text) is None, text
    text = GOOD.read_text().replace("    mass: 0.15", "    offset: +pi/2\n    mass: 0.15", 1)
    from generator.spec import parse_spec

    spec = parse_spec(text, "x.yaml")
    assert math.isclose(spec.links[0].theta.value, math.pi / 2)
    assert spec.links[0].theta.text == "pi/2"  # exact for SymPy


PUMA = GOOD.parent / "puma560.yaml"
ORIENTATION_MSG = "the orientation is one rotation vector: list rx, ry, rz together"
POSE_CASES = [  # a spatial arm's task: the orientation is one rotation vector, last
    ("task: [x, y, rx, ry, rz]", None),
    ("task: [x, y, z, rx, ry]", ORIENTATION_MSG),
    ("task: [rx, ry, rz, x, y, z]", ORIENTATION_MSG),
    ("task: [x, y, z, rz, ry, rx]", ORIENTATION_MSG),
    ("task: [x, rx, y, ry, z, rz]", ORIENTATION_MSG),
    ("task: [x, y, z, rx, ry, rz, phi]", "task[6]: got 'phi' (allowed: x, y, z, rx, ry, rz)"),
    ("task: [x, y, z, rx, ry, rz, rx]", "a task coordinate is listed twice"),
]


@pytest.mark.parametrize("task,expected", POSE_CASES, ids=[c[0] for c in POSE_CASES])
def test_pose_task_lists_are_checked(tmp_path, task, expected):
    """A position subset then rx, ry, rz is a task; anything else that names an
    orientation coordinate is a located error (exit 2, nothing written)."""
    from generator.spec import parse_spec

    text = PUMA.read_text()
    old = next(ln for ln in text.splitlines() if ln.startswith("task:"))
    if expected is None:
        assert parse_spec(text.replace(old, task)).task[-3:] == ("rx", "ry", "rz")
        return
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(old, task))
    out = tmp_path / "out"
    result = CliRunner().invoke(main, [str(bad), "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert expected in result.output and f"{bad}:" in result.output
    assert "Traceback" not in result.output and not out.exists()


def test_a_planar_arm_has_no_rotation_vector(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.read_text().replace("task: [x, y, phi]", "task: [x, y, rz]"))
    result = CliRunner().invoke(main, [str(bad), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2 and "task[2]: got 'rz' (allowed: x, y, phi)" in result.output
