"""Property-based fuzzing of the scenario loader (same strict loader as specs): every
hostile scenario gives the located ScenarioError, never another exception."""

from __future__ import annotations

import pytest
from conftest import ROOT
from fuzz_yaml import CLASSICS, FUZZ, located, mutated
from hypothesis import given
from hypothesis import strategies as st

from hil_runner.package import load_package
from hil_runner.scenario import Scenario, ScenarioError, load_scenario

SCENARIOS = {"paper": "planar3", "paper-literal": "planar3", "scara4-circle": "scara4",
             "puma560-circle": "puma560", "scara4-auto": "scara4", "planar3-excite": "planar3"}
TEXTS = {s: (ROOT / "scenarios" / f"{s}.yaml").read_text() for s in SCENARIOS}
# and one with every sensor model (noise of each signal, a torque sensor, an encoder)
SCENARIOS["planar3-sensors"] = "planar3"
TEXTS["planar3-sensors"] = TEXTS["planar3-excite"] + (
    "plant:\n  encoder_counts: 65536\n  seed: 3\n  noise: {q: 1e-4, q_dot: 1e-3, x: 1e-4, "
    "x_dot: 1e-3, tau: [0.05, 0.02, 0.01]}\n")
# and one with everything plant.unmodeled adds (the MuJoCo plant's items)
SCENARIOS["planar3-unmodeled"] = "planar3"
TEXTS["planar3-unmodeled"] = TEXTS["paper"] + (
    "plant:\n  unmodeled:\n    armature: [1.0e-4, 1.0e-4, 5.0e-5]\n    damping: 0.01\n"
    "    frictionloss: [0.01, 0.0, 0.02]\n    joint_limits: stops\n    delay: 2\n"
    "    actuator_lag: 5.0e-4\n    contact: {height: 0.16, radius: 0.005}\n")
PACKAGES = {r: load_package(ROOT / "generated" / r) for r in set(SCENARIOS.values())}


def _check(text: str, robot: str, tmp_path) -> str:
    """"refused" (a located error) or "accepted" (a scenario); anything else fails."""
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    try:
        sc = load_scenario(path, PACKAGES[robot])
    except ScenarioError as exc:
        assert exc.problems
        for problem in exc.problems:
            assert located(problem, str(path)), problem
        return "refused"
    assert isinstance(sc, Scenario)
    assert "/" not in sc.name and ".." not in sc.name
    return "accepted"


def test_mutated_shipped_scenarios_give_located_errors_only(tmp_path_factory):
    """Located errors only, and both outcomes reached (counted by this test itself)."""
    seen = {"accepted": 0, "refused": 0}

    @FUZZ
    @given(data=st.data())
    def one(data):
        name = data.draw(st.sampled_from(sorted(SCENARIOS)))
        seen[_check(data.draw(mutated(TEXTS[name])), SCENARIOS[name],
                    tmp_path_factory.mktemp("s"))] += 1

    one()
    assert seen["refused"] > 0 and seen["accepted"] > 0, seen


@pytest.mark.parametrize("text", CLASSICS, ids=range(len(CLASSICS)))
def test_hostile_classics_give_located_errors(text, tmp_path):
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, PACKAGES["planar3"])
    for problem in info.value.problems:
        assert located(problem, str(path)), problem

