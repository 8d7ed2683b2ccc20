"""Schema 2: a manifest of another schema, or one without an entry schema 2 requires, is
refused with what to do; every shipped package is of this schema and holds them all."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from contract.manifest import REQUIRED, SCHEMA_VERSION, ManifestError, read_manifest

ROOT = Path(__file__).resolve().parents[2]
PLANAR3 = ROOT / "generated" / "planar3"


def _copy(tmp_path: Path, edit) -> Path:
    out = tmp_path / "pkg"
    out.mkdir()
    shutil.copy(PLANAR3 / "manifest.json", out)
    shutil.copy(PLANAR3 / "spec.yaml", out)
    man = json.loads((out / "manifest.json").read_text())
    edit(man)
    (out / "manifest.json").write_text(json.dumps(man))
    return out


def test_the_shipped_packages_are_of_this_schema():
    for manifest in (ROOT / "generated").glob("*/manifest.json"):
        assert read_manifest(manifest.parent)["schema"] == SCHEMA_VERSION == 2


def test_a_schema_1_package_is_refused_with_the_command_that_remakes_it(tmp_path):
    pkg = _copy(tmp_path, lambda m: m.update(schema=1))
    with pytest.raises(ManifestError, match=r"schema 1, this version reads schema 2: "
                                            r"regenerate it with `codegen .*spec.yaml --out"):
        read_manifest(pkg)


@pytest.mark.parametrize("entry", REQUIRED)
def test_each_required_entry_is_required(tmp_path, entry):
    def drop(man: dict) -> None:
        *path, last = entry.split(".")
        node = man
        for key in path:
            node = node[key]
        del node[last]

    with pytest.raises(ManifestError) as info:
        read_manifest(_copy(tmp_path, drop))
    listed = str(info.value).split(" lacks ", 1)[1].split(": regenerate")[0].split(", ")
    assert entry in listed


def test_an_entry_of_the_wrong_kind_is_missing(tmp_path):
    pkg = _copy(tmp_path, lambda m: m.update(controller=["not", "a", "table"]))
    with pytest.raises(ManifestError, match="controller.prefix"):
        read_manifest(pkg)
