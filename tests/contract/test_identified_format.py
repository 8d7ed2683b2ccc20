"""contract/identified.py: what the runner writes, both readers read back exactly."""

from __future__ import annotations

import math

import pytest
import yaml

from contract import identified


def test_header_and_entry_read_back_exactly():
    x, s = 0.1 + 0.2, 3.14159e-7
    text = "\n".join([*identified.header("planar3", "ab" * 32),
                      "a_d:", f"  p1: {identified.entry(x, s)}"]) + "\n"
    data = yaml.safe_load(text)
    assert identified.fitted_for(data, "planar3", "ab" * 32)
    assert not identified.fitted_for(data, "planar3", "cd" * 32)
    assert not identified.fitted_for(data, "puma560", "ab" * 32)
    assert identified.value(data["a_d"]["p1"]) == x  # shortest round trip: the same bits
    assert math.isclose(data["a_d"]["p1"]["std"], s, rel_tol=1e-6)


@pytest.mark.parametrize(("item", "want"), [
    (1.5, 1.5), (2, 2.0), ({"value": -3.0, "std": 1}, -3.0), (True, None), ("1.0", None),
    (float("nan"), None), (float("inf"), None), (10 ** 400, None), ({"std": 1.0}, None),
    (None, None), ([1.0], None)])
def test_a_value_is_a_finite_number_or_none(item, want):
    assert identified.value(item) == want


def test_not_a_mapping_is_fitted_for_nothing():
    assert not identified.fitted_for(["robot", "planar3"], "planar3", "x")
    assert set(identified.WRITERS) == {"a_d", "a_k"}
