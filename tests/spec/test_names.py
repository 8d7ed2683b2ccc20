"""Robot names: every name the docs call valid generates, every one they refuse is
refused with the rule, and a URDF's name is made a valid one."""

from __future__ import annotations

import pytest
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from contract.located import is_robot_name, robot_name_from
from generator.spec import SpecError, parse_spec

PLANAR3 = (ROOT / "robots" / "planar3.yaml").read_text()


@pytest.mark.parametrize("name", ["planar3", "ur5", "my_arm_2", "A", "x" * 32, "a1_b2_c3"])
def test_valid_names_generate(name):
    """Derived and turned into CasADi functions (the step that refused 'a__b')."""
    from generator.numeric.kernels import casadi_functions
    from generator.robot_model import build_model

    spec = parse_spec(PLANAR3.replace("name: planar3", f"name: {name}"), "n.yaml")
    fns = casadi_functions(build_model(spec, regroup=False))
    assert all(f.name().startswith(f"{name}_") for f in fns.values())


@pytest.mark.parametrize("name", ["my__arm", "arm_", "_arm", "3arm", "x" * 33, "a-b", "a b",
                                  "ä"])
def test_names_near_casadi_rules_are_refused_with_the_rule(name):
    with pytest.raises(SpecError, match="single underscores, not ending in '_'"):
        parse_spec(PLANAR3.replace("name: planar3", f"name: '{name}'"), "n.yaml")
    assert not is_robot_name(name)


@pytest.mark.parametrize("text,made", [("my--arm__", "my_arm"), ("ur5_robot", "ur5_robot"),
                                       ("__x__y__", "x_y"), ("7dof", "r7dof"), ("", "robot"),
                                       ("-" * 40, "robot"), ("a" * 31 + "_b", "a" * 31)])
def test_a_urdf_name_is_made_a_valid_one(text, made):
    assert robot_name_from(text) == made and is_robot_name(made)


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="ab_Z9", min_size=1, max_size=40))
def test_names_near_casadi_rules(name):
    """Names made of letters, digits and underscores in every arrangement: the rule
    accepts exactly those CasADi takes as a prefix (its own check, on a tiny function
    named as the package's kernels are), and the spec reader agrees with the rule."""
    import casadi as ca

    x = ca.SX.sym("x")
    try:
        ca.Function(f"{name}_fk", [x], [x])
        casadi_ok = len(name) <= 32 and name[0].isalpha()
    except RuntimeError:
        casadi_ok = False
    if is_robot_name(name):
        assert casadi_ok, name
    spec_ok = True
    try:
        parse_spec(PLANAR3.replace("name: planar3", f"name: '{name}'"), "n.yaml")
    except SpecError:
        spec_ok = False
    assert spec_ok == is_robot_name(name), name
