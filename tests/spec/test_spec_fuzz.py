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


def _check(text: str) -> str:
    """"refused" (a located error) or "accepted" (a spec); anything else fails."""
    try:
        spec = parse_spec(text, "fuzz.yaml")
    except SpecError as exc:
        assert exc.problems, "a SpecError with no problem in it"
        for problem in exc.problems:
            assert located(problem, "fuzz.yaml"), problem
        return "refused"
    assert isinstance(spec, RobotSpec)
    return "accepted"


def test_mutated_shipped_specs_give_located_errors_only():
    """Located errors only; and the mutations are only worth their count if they made
    both valid and invalid specs (counted by this test itself)."""
    seen = {"accepted": 0, "refused": 0}

    @FUZZ
    @given(data=st.data())
    def one(data):
        name = data.draw(st.sampled_from(SHIPPED))
        seen[_check(data.draw(mutated(TEXTS[name])))] += 1

    one()
    assert seen["refused"] > 0 and seen["accepted"] > 0, seen


@pytest.mark.parametrize("text", CLASSICS, ids=range(len(CLASSICS)))
def test_hostile_classics_give_located_errors(text):
    with pytest.raises(SpecError) as info:
        parse_spec(text, "fuzz.yaml")
    for problem in info.value.problems:
        assert located(problem, "fuzz.yaml"), problem

