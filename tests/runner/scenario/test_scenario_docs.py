"""docs/scenario.md documents every key the scenario loader accepts: a key added to the
loader and not to the page fails here. And every key of every shipped scenario is one
the loader knows (so the shipped files are examples of the page)."""

from __future__ import annotations

import re

import pytest
import yaml
from conftest import ROOT

from hil_runner.scenario import definitions, fourier, gains
from hil_runner.scenario.load import shipped_scenarios

PAGE = (ROOT / "docs" / "scenario.md").read_text()
# every inline literal in backticks on the page (not the examples' code blocks), and the
# words inside them
PROSE = re.sub(r"```.*?```", "", PAGE, flags=re.S)
DOCUMENTED = {w for block in re.findall(r"`([^`\n]+)`", PROSE)
              for w in re.findall(r"[A-Za-z_][A-Za-z_0-9]*", block)}
KEYS = {
    "top": definitions.TOP_KEYS, "trajectory": definitions.TRAJECTORY_KEYS, "spin": definitions.SPIN_KEYS,
    "fourier": fourier.FOURIER_KEYS,
    "initial_state": definitions.INITIAL_KEYS, "safety": definitions.SAFETY_KEYS,
    "projection": definitions.PROJECTION_KEYS, "plant": definitions.PLANT_KEYS,
    "noise": definitions.NOISE_KEYS, "gains": (*definitions.CONTROLLERS, *definitions.GAIN_KEYS),
    "estimates": definitions.ESTIMATE_KEYS, "stop": definitions.STOP_KEYS,
    "normalised forms": tuple(w for w in gains.FORMS.values() if w) + ("auto",),
}


@pytest.mark.parametrize("section", sorted(KEYS))
def test_every_key_the_loader_accepts_is_documented(section):
    missing = [k for k in KEYS[section] if k not in DOCUMENTED]
    assert not missing, f"docs/scenario.md does not document {section} keys {missing}"


def test_the_check_can_fail():
    assert "no_such_key_anywhere" not in DOCUMENTED


def _keys(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield path, k
            yield from _keys(v, path + (k,))


def test_the_shipped_scenarios_use_documented_keys():
    for name, path in shipped_scenarios().items():
        data = yaml.safe_load(path.read_text())
        for where, key in _keys(data):
            if where[:1] == ("estimates",) and len(where) > 1 or where[-1:] in (("Gamma_d",),
                                                                              ("hold",)):
                continue  # parameter names, kinds, task coordinates: the package's
            assert str(key) in DOCUMENTED, f"{name}: {'.'.join(map(str, where + (key,)))}"
