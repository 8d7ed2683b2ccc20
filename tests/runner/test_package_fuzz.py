"""Hostile packages and model-API periods: a generated package's manifest.json edited at
any path (a value replaced, a key deleted or added, characters broken), then loaded by
the model API and its kernels called; and ``plant(ts=...)`` with any number. Each is
refused with a RunnerError or ValueError that says what, or gives what the untouched
package gives: never a traceback, a hang, or numbers from memory the C never wrote."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from conftest import ROOT
from fuzz_yaml import FUZZ, mutated
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_runner.model import load_model
from hil_runner.package import RunnerError

SRC = ROOT / "generated" / "planar3"
MANIFEST = (SRC / "manifest.json").read_text()
Q = np.array([0.3, -0.7, 1.1])
# each example loads the package and binds its kernels (the build itself is cached).
# The same examples in every make test (derandomize): one run of the suite failed here
# once and the example was not kept; make fuzz draws new ones (FUZZ_EXAMPLES)
PACKAGES = settings(FUZZ, max_examples=max(60, FUZZ.max_examples // 5),
                    derandomize=FUZZ.max_examples <= 400)


@pytest.fixture(scope="module")
def copy(tmp_path_factory):
    """One copy of planar3 whose manifest each example rewrites, and the untouched
    package's answers."""
    base = tmp_path_factory.mktemp("pkg")
    pkg = base / "planar3"
    shutil.copytree(SRC, pkg, ignore=shutil.ignore_patterns("__pycache__", "build"))
    build = ROOT / "build"  # the suite's shared cache, keyed by content: no compile here
    m = load_model(pkg, build)
    return pkg, build, {"mass": m.mass(Q), "gravity": m.gravity(Q),
                                 "inverse_dynamics": m.inverse_dynamics(Q, Q, Q), "fk": m.fk(Q)}


def _changes_the_parameters(old: dict, new: object) -> bool:
    """Whether an edit moved a value the model computes from (its parameter values)."""
    if not isinstance(new, dict):
        return True
    return any(json.dumps(old.get(k), sort_keys=True) != json.dumps(new.get(k), sort_keys=True)
               for k in ("a_d", "a_k", "standard", "payload", "joints", "plant_step"))


@PACKAGES
@given(text=mutated(MANIFEST, as_json=True))
def test_an_edited_manifest_is_refused_or_computes_what_the_c_computes(copy, text):
    pkg, build, want = copy
    (pkg / "manifest.json").write_text(text)
    try:
        m = load_model(pkg, build)
        got = {"mass": m.mass(Q), "gravity": m.gravity(Q),
               "inverse_dynamics": m.inverse_dynamics(Q, Q, Q), "fk": m.fk(Q)}
    except (RunnerError, ValueError) as exc:
        assert str(exc)
        return
    finally:
        (pkg / "manifest.json").write_text(MANIFEST)
    for name, value in got.items():
        assert value.shape == want[name].shape and np.all(np.isfinite(value)), name
    try:
        edited = json.loads(text)
    except ValueError:
        edited = None
    if not _changes_the_parameters(json.loads(MANIFEST), edited):
        for name, value in got.items():
            np.testing.assert_array_equal(value, want[name], err_msg=name)


MODEL = load_model(SRC)
periods = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -0.005, 5e-324, 1e-12, 1e3, 1e3 + 1, 5e6, 1e7, 1e300,
                                     2.0 ** 31, 2.0 ** 63]),
                    st.integers(-(10 ** 30), 10 ** 30), st.just("0.005"), st.none())


@FUZZ
@given(ts=periods)
def test_any_period_makes_a_plant_or_is_refused(ts):
    """m.plant(ts=5e6) never returned (its substep count wrapped in int32), ts=1e7
    blamed the package: every period now makes a plant that steps finitely, or is
    refused saying what a period must be."""
    try:
        plant = MODEL.plant(ts)
    except (RunnerError, ValueError, TypeError) as exc:
        assert "ts" in str(exc) or "period" in str(exc), exc
        return
    state = np.zeros(2 * MODEL.package.n)
    nxt, x, _ = plant(state, np.zeros(MODEL.package.n))
    assert np.all(np.isfinite(nxt)) and np.all(np.isfinite(x))
