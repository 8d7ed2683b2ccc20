"""A generated package as the runner sees it: manifest.json, plant.py and C sources.

The runner reads only what ``codegen`` wrote into ``generated/<name>/``; every size,
name and layout comes from the manifest, so any generated robot runs.
"""

from __future__ import annotations

import importlib.util
import json
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType


class RunnerError(Exception):
    """A problem the user can fix; the message says what and how."""


@dataclass
class Package:
    path: Path
    manifest: dict
    _plant: ModuleType | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.manifest["robot"]

    @property
    def n(self) -> int:
        return int(self.manifest["n"])

    @property
    def m(self) -> int:
        return len(self.manifest["task"])

    @property
    def a_d_names(self) -> list[str]:
        return [p["name"] for p in self.manifest["a_d"]]

    @property
    def a_d_kinds(self) -> list[str]:
        return [p["kind"] for p in self.manifest["a_d"]]

    @property
    def a_k_names(self) -> list[str]:
        return [p["name"] for p in self.manifest["a_k"]]

    @property
    def torque_limits(self) -> list[float | None]:
        return [j["torque_limit"] for j in self.manifest["joints"]]

    @property
    def plant(self) -> ModuleType:
        """plant.py imported as a module (once)."""
        if self._plant is None:
            spec = importlib.util.spec_from_file_location(f"_plant_{self.name}",
                                                          self.path / "plant.py")
            module = importlib.util.module_from_spec(spec)
            assert spec.loader is not None
            spec.loader.exec_module(module)
            self._plant = module
        return self._plant

    def has(self, *files: str) -> bool:
        return all((self.path / f).is_file() for f in files)


def load_package(path: str | Path) -> Package:
    path = Path(path)
    manifest_file = path / "manifest.json"
    if not manifest_file.is_file():
        raise RunnerError(f"{path} is not a generated package (no manifest.json): generate "
                          f"one with `codegen robots/<name>.yaml` and pass "
                          f"--robot generated/<name>")
    try:
        manifest = json.loads(manifest_file.read_text())
    except ValueError as exc:
        raise RunnerError(f"{manifest_file} is not valid JSON ({exc}): regenerate the "
                          "package with codegen") from exc
    if manifest.get("generator") != "manipgen" or "controller" not in manifest:
        raise RunnerError(f"{path} was not made by this version of codegen (its manifest has "
                          "no controller section): regenerate it with codegen")
    return Package(path=path, manifest=manifest)
