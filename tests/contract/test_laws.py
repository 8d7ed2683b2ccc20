"""The law table (contract/laws.py) agrees with itself, with the C every package holds
and with the docs, since every reader outside a law's own C trusts it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from contract.laws import ADAPTIVE, AUTO, LAW, LAWS, laws_reading
from contract.manifest import GAIN_FIELDS, KINDS

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.parent for p in (ROOT / "generated").glob("*/manifest.json"))


def test_codes_run_from_zero_in_table_order():
    # controller.c's config_ok accepts kind between the first row's code and the last's
    assert [law.code for law in LAWS] == list(range(len(LAWS)))
    assert KINDS == {law.name: law.code for law in LAWS}


@pytest.mark.parametrize("law", LAWS, ids=lambda law: law.name)
def test_a_row_is_consistent(law):
    assert set(law.gains) <= set(GAIN_FIELDS)
    assert set(law.auto) <= set(law.gains), "auto derives only gains the law reads"
    assert set(law.fixed) <= set(law.gains) and not set(law.fixed) & set(law.auto)
    assert (law.auto_alpha is not None) == ("alpha" in law.auto)
    assert bool(law.kernel_calls) == law.adapts
    assert re.fullmatch(r"[a-z][a-z0-9_]*", law.name)


def test_derived_lists():
    assert ADAPTIVE == tuple(n for n in LAW if LAW[n].adapts)
    assert AUTO == ("rv", "rvs")
    assert laws_reading("W") == ("rvs",) and laws_reading("beta") == ("rv",)
    assert set(laws_reading("K")) == set(LAW)


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.name)
def test_every_package_holds_the_table(package):
    manifest = json.loads((package / "manifest.json").read_text())
    assert manifest["controller"]["kinds"] == KINDS
    header = (package / "controller.h").read_text()
    P = manifest["robot"].upper()
    defines = dict(re.findall(rf"#define {P}_CTRL_(\w+)\s+(\d+)", header))
    assert {k.lower(): int(v) for k, v in defines.items()} == KINDS
    source = (package / "controller.c").read_text()
    first, last = LAWS[0].name.upper(), LAWS[-1].name.upper()
    assert f"cfg->kind < {P}_CTRL_{first} || cfg->kind > {P}_CTRL_{last}" in source
    kernels = {k["name"].split(f"{manifest['robot']}_", 1)[1] for k in manifest["kernels"]}
    for law in LAWS:
        assert set(law.kernel_calls) <= kernels, law.name
        for name in law.kernel_calls:  # the step really calls it
            assert re.search(rf"\b{manifest['robot']}_{name}\(", source), name


def test_docs_name_every_law():
    text = (ROOT / "docs" / "controllers.md").read_text()
    for law in LAWS:
        assert re.search(rf"\b{law.name}\b", text, re.IGNORECASE), law.name
