"""Every class of spec mistake: a located message (file:line: key.path: ...) and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from generator.cli import main

GOOD = Path(__file__).resolve().parents[2] / "robots" / "planar3.yaml"

CASES = [  # (what to replace, replacement, expected fragment of the message)
    ("convention: planar", "convention: polar", "convention: got 'polar' (allowed: planar, dh, mdh)"),
    ("    joint: revolute\n    length: 0.09", "    joint: hinge\n    length: 0.09",
     "links[0].joint: got 'hinge' (allowed: revolute, prismatic)"),
    ("    mass: 0.15", "    mass: -0.15", "links[0].mass: must be >= 0, got -0.15"),
    ("    mass: 0.15", "    mass: heavy", "links[0].mass: expected a number, got 'heavy'"),
    ("    length: 0.063", "    lenght: 0.063", "links[1].lenght: unknown key 'lenght'"),
    ("name: planar3", "name: 3arm", "name: got '3arm'; must be a C identifier"),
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
