"""The base parameters are truly minimal: their number is the rank of the regressor, not
one more for a column of rounding noise (issue: the Baxter's hz_2, 1.5e-17 of the
largest column, was kept as a 51st parameter of a rank-50 regressor); codegen verify
reports the rank and condition of Y_d."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT, example_robot_urdf, pinocchio_chain

import generator.numeric.base_parameters as bp
from generator.robot_model import build_model
from generator.spec import parse_spec
from generator.spec.urdf import spec_text


def test_the_baxter_left_arm_has_as_many_base_parameters_as_pinocchio_finds_rank():
    """Pinocchio's joint-torque regressor of the same 7 joints (its own reading of the
    URDF), stacked over 200 random states, has rank 43; the URDF's damping adds one
    viscous column per joint: 50, which ours must be (it was 51)."""
    pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) is not installed")
    path = example_robot_urdf("baxter_description/urdf/baxter.urdf")
    base, tip = "left_arm_mount", "left_gripper"
    spec = parse_spec(spec_text(path, base, tip, name="baxter"))
    model = build_model(spec)
    pm = pinocchio_chain(pin, path, base, tip)
    data = pm.createData()
    rng = np.random.default_rng(0)
    Y = np.vstack([pin.computeJointTorqueRegressor(pm, data, *(rng.uniform(-3, 3, 7)
                                                              for _ in range(2)),
                                                   rng.uniform(-10, 10, 7))
                   for _ in range(200)])
    norms = np.linalg.norm(Y, axis=0)
    live = norms > 1e-12 * norms.max()
    s = np.linalg.svd(Y[:, live] / norms[live], compute_uv=False)
    rank = int(np.sum(s > 1e-10 * s[0]))
    friction = sum(1 for lk in spec.links if lk.viscous) + sum(1 for lk in spec.links
                                                              if lk.coulomb)
    assert rank == 43
    assert len(model.base.parameters) == rank + friction == 50
    assert not [p for p in model.base.parameters if p.label == "hz_2"]


def test_a_column_that_is_zero_only_in_floating_point_is_not_a_parameter(monkeypatch):
    """The PUMA 560 with its quarter-turn twists written as the double nearest pi/2
    (cos of it is 6e-17, not 0): columns that vanish exactly become rounding noise. The
    base set is the exact arm's, the same 22 with the same labels; with the old zero
    test (a column compared with itself) the noise is taken for a parameter and the
    grouping cannot reproduce the regressor."""
    exact = (ROOT / "robots" / "puma560.yaml").read_text()
    rounded = exact.replace("alpha: pi/2", "alpha: 1.5707963267948966").replace(
        "alpha: -pi/2", "alpha: -1.5707963267948966")
    assert rounded != exact
    want = [p.label for p in build_model(parse_spec(exact)).base.parameters]
    got = [p.label for p in build_model(parse_spec(rounded)).base.parameters]
    assert got == want and len(got) == 22
    monkeypatch.setattr(bp, "ZERO_COLUMN", 0.0)
    try:
        old = [p.label for p in build_model(parse_spec(rounded)).base.parameters]
    except AssertionError:
        return  # the proof of the grouping caught it
    assert old != want, "the old zero test kept the same set: this test would not fail"


def test_verify_reports_rank_and_condition(tmp_path):
    """The identifiability row: full rank and a small condition on a shipped package;
    a package whose regressor has a dependent column (a copy of another) is refused."""
    from generator.verify.check import identifiability

    class Fake:
        """regressor_d of a 2-parameter arm whose two columns are equal."""

        def __call__(self, name, q, cs, qd, v, w):
            col = np.array([[np.sin(q[0]) * w[0]], [0.0]])
            return [np.hstack([col, col * (1 + 1e-15)])]

    man = {"n": 2, "a_d": [{"value": 1.0}, {"value": 2.0}]}
    rank, p, cond = identifiability(man, Fake(), np.random.default_rng(0))
    assert p == 2 and (rank < 2 or cond > 1e10)
