"""A written package's kernels, compiled and callable by name (for ``codegen verify``).

The build and the calling convention are ``contract.native``'s, the same the runner
uses; shapes and work sizes come from ``manifest.json``, so any generated robot serves.
"""

from __future__ import annotations

import ctypes
import json
from pathlib import Path

import numpy as np

from contract.native import CasadiKernel, build, manifest_kernel


class CompiledKernels:
    """The kernels of ``package`` compiled as ``precision`` (double | float)."""

    def __init__(self, package: str | Path, precision: str = "double",
                 build_dir: str | Path | None = None, flags: tuple[str, ...] = ()):
        self.package = Path(package)
        self.manifest = json.loads((self.package / "manifest.json").read_text())
        self.precision = precision
        stem = "kernels" if precision == "double" else "kernels_float"
        out = Path(build_dir) if build_dir else self.package.parent.parent / "build"
        lib = build([self.package / f"{stem}.c"], out, f"{self.manifest['robot']}_{stem}",
                    flags=flags)
        self.lib = ctypes.CDLL(str(lib))
        self.kernels = {k["name"]: k for k in self.manifest["kernels"]}
        self._fns: dict[str, CasadiKernel] = {}

    def __call__(self, name: str, *args: np.ndarray) -> list[np.ndarray]:
        """Evaluate kernel ``name`` (with or without the robot prefix)."""
        full = name if name in self.kernels else f"{self.manifest['robot']}_{name}"
        fn = self._fns.get(full)
        if fn is None:
            entry = dict(self.kernels[full])
            if self.precision == "float":  # the float build's own symbol names
                entry["name"] = entry.get("float_name", entry["name"])
            fn = self._fns[full] = manifest_kernel(self.lib, entry,
                                                   single=self.precision == "float")
        return fn(*args)
