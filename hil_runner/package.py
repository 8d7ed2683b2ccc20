"""A generated package as the runner sees it: manifest.json, plant.py and C sources.

The runner reads only what ``codegen`` wrote into ``generated/<name>/``; every size,
name and layout comes from the manifest, so any generated robot runs.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from contract.manifest import ManifestError, read_manifest

if TYPE_CHECKING:
    import numpy as np


class RunnerError(Exception):
    """A problem the user can fix; the message says what and how (exit 2: bad input)."""

    exit_code = 2


class BuildFailure(RunnerError):
    """The package's C did not compile or link here: the run could not be made (exit 1,
    as the README's exit codes say), not a mistake in the input."""

    exit_code = 1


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
    def joint_names(self) -> list[str]:
        return [j["name"] for j in self.manifest["joints"]]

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
    def a_d_values(self) -> np.ndarray:
        """The spec's base parameters a_d (the manifest's values)."""
        import numpy as np  # here: the command line's --help loads this module

        return np.array([float(p["value"]) for p in self.manifest["a_d"]])

    @property
    def a_k_values(self) -> np.ndarray:
        """The spec's uncertain lengths a_k."""
        import numpy as np

        return np.array([float(p["value"]) for p in self.manifest["a_k"]])

    @property
    def torque_limits(self) -> list[float | None]:
        return [j["torque_limit"] for j in self.manifest["joints"]]

    @property
    def default_baud(self) -> int:
        """The firmware's baud rate: the least standard one whose period fits."""
        return int(self.manifest["protocol"]["default_baud"])

    @property
    def plant(self) -> ModuleType:
        """plant.py imported as a module (once)."""
        if self._plant is None:
            if not self.has("plant.py"):
                raise RunnerError(f"{self.path} has no plant.py (the runner reads the "
                                  "model's true values and kinematics from it): regenerate "
                                  "the package with codegen, or copy it whole")
            spec = importlib.util.spec_from_file_location(f"_plant_{self.name}",
                                                          self.path / "plant.py")
            module = importlib.util.module_from_spec(spec)
            assert spec.loader is not None
            spec.loader.exec_module(module)
            self._plant = module
        return self._plant

    def has(self, *files: str) -> bool:
        return all((self.path / f).is_file() for f in files)


def _inconsistent(m: dict) -> str:
    """What in a manifest contradicts the rest of it ("" if nothing)."""
    try:
        n, task = int(m["n"]), m["task"]
        if len(m["joints"]) != n:
            return f"n = {n} but {len(m['joints'])} joints"
        if not task or len(task) > n:
            return f"{len(task)} task coordinates for {n} joints"
        sizes = {"K": n * n, "W": len(task) ** 2, "a_d0": len(m["a_d"]),
                 "a_k0": len(m["a_k"]), "tau_max": n}
        fields = {f["name"]: f["count"] for f in m["controller"]["config_fields"]}
        wrong = [k for k, v in sizes.items() if fields.get(k) != v]
        if wrong:
            return f"the controller's config field {wrong[0]} holds {fields.get(wrong[0])} " \
                   f"values, the arm needs {sizes[wrong[0]]}"
        names = {k["name"] for k in m["kernels"]}
        listed = m["lanes"]["kernels"]
        if not isinstance(listed, list) or not all(
                isinstance(k, str) and k in names for k in listed):
            return "its lanes entry lists kernels the package does not have"
    except (KeyError, TypeError, ValueError) as exc:
        return f"an entry is missing or of the wrong type ({exc})"
    return ""


def load_package(path: str | Path) -> Package:
    """The package at ``path``; RunnerError naming the fix if it is not one we can run
    (its manifest checked for consistency here, so that no error later blames the
    scenario for a damaged package)."""
    path = Path(path)
    try:
        manifest = read_manifest(path)
    except ManifestError as exc:
        raise RunnerError(str(exc)) from None
    why = _inconsistent(manifest)
    if why:
        raise RunnerError(f"{path}/manifest.json is inconsistent ({why}): regenerate the "
                          "package with codegen")
    return Package(path=path, manifest=manifest)
