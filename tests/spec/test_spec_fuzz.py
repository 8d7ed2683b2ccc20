"""Property-based fuzzing of the spec loader: hostile input gives the located error,
never another exception (FUZZ_EXAMPLES examples per test; `make fuzz` runs longer)."""

from __future__ import annotations

import pytest
from conftest import ROOT, SHIPPED
from fuzz_yaml import CLASSICS, FUZZ, located, mutated
from hypothesis import given
from hypothesis import strategies as st

from generator.spec import RobotSpec, SpecError, parse_spec

TEXTS = {name: (ROOT / "robots" / f"{name}.yaml").read_text() for name in SHIPPED}
counts = {"accepted": 0, "refused": 0}


def _check(text: str) -> None:
    try:
        spec = parse_spec(text, "fuzz.yaml")
    except SpecError as exc:
        assert exc.problems, "a SpecError with no problem in it"
        for problem in exc.problems:
            assert located(problem, "fuzz.yaml"), problem
        counts["refused"] += 1
        return
    assert isinstance(spec, RobotSpec)
    counts["accepted"] += 1


@FUZZ
@given(data=st.data())
def test_mutated_shipped_specs_give_located_errors_only(data):
    name = data.draw(st.sampled_from(SHIPPED))
    _check(data.draw(mutated(TEXTS[name])))


@pytest.mark.parametrize("text", CLASSICS, ids=range(len(CLASSICS)))
def test_hostile_classics_give_located_errors(text):
    with pytest.raises(SpecError) as info:
        parse_spec(text, "fuzz.yaml")
    for problem in info.value.problems:
        assert located(problem, "fuzz.yaml"), problem


def test_fuzz_reached_both_outcomes():
    """The mutation fuzz above is only worth its count if it produced both valid and
    invalid specs (run in the same session, after it)."""
    if sum(counts.values()) == 0:
        pytest.skip("run together with the fuzz test")
    print(f"spec fuzz: {counts}")
    assert counts["refused"] > 0 and counts["accepted"] > 0, counts
