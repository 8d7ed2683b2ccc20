"""A package made from a URDF names its joints as the URDF does (<joint name=...>), in
the manifest and in plant.py, not by the links they move; a spec may name them too."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

from click.testing import CliRunner
from conftest import ROOT

from generator.cli import main as codegen
from generator.spec import parse_spec

URDF = ROOT / "robots" / "example_arm.urdf"


def test_a_urdf_package_carries_the_urdf_joint_names(tmp_path):
    tree = ET.parse(URDF)
    moving = [j.get("name") for j in tree.iter("joint")
              if j.get("type") in ("revolute", "continuous", "prismatic")]
    res = CliRunner().invoke(codegen, [str(URDF), "--base", "base_link", "--tip", "tool",
                                       "--precision", "double", "--out", str(tmp_path / "p")])
    assert res.exit_code == 0, res.output
    man = json.loads((tmp_path / "p" / "manifest.json").read_text())
    assert [j["name"] for j in man["joints"]] == moving
    assert all(j["link"] != j["name"] for j in man["joints"])  # the links are named apart
    assert f"JOINT_NAMES = {moving!r}" in (tmp_path / "p" / "plant.py").read_text()


def test_a_spec_may_name_its_joints_and_a_bad_name_is_refused():
    base = (ROOT / "robots" / "planar3.yaml").read_text()
    named = base.replace("  - name: link1\n", "  - name: link1\n    joint_name: shoulder\n", 1)
    assert named != base
    spec = parse_spec(named)
    assert spec.links[0].joint_label == "shoulder" and spec.links[1].joint_label == "link2"
    bad = base.replace("  - name: link1\n", "  - name: link1\n    joint_name: [1, 2]\n", 1)
    try:
        parse_spec(bad)
    except Exception as exc:  # SpecError, located
        assert "joint_name" in str(exc)
    else:
        raise AssertionError("a joint_name that is not text was accepted")


def test_codegen_warns_of_an_uncertain_length_that_is_zero(tmp_path):
    """An uncertain length of 0 in the spec: its scale-based estimates stay 0. codegen
    says so (and still writes the package: the arm is valid)."""
    base = (ROOT / "robots" / "scara4.yaml").read_text()
    assert "uncertain: [a1, a2, tool_z]" in base
    text = base.replace("tool: {offset: [0.0, 0.0, 0.05]}", "tool: {offset: [0.0, 0.0, 0.0]}")
    assert text != base
    path = tmp_path / "zero.yaml"
    path.write_text(text)
    res = CliRunner().invoke(codegen, [str(path), "--precision", "double", "--out",
                                       str(tmp_path / "p")])
    assert res.exit_code == 0, res.output
    assert "warning: the uncertain length tool_z is 0" in res.output
