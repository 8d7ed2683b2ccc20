"""Build a generated package's kernels as a shared library and call them via ctypes.

One small wrapper class per compiled artefact (as acados_template does): it reads
shapes and work sizes from ``manifest.json``, so it serves any generated robot.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import subprocess
from pathlib import Path

import numpy as np

CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Wpedantic",
          "-Wconversion", "-Wfloat-conversion", "-Wdouble-promotion", "-Werror"]


class CompiledKernels:
    """The kernels of ``package`` compiled as ``precision`` (double | float)."""

    def __init__(self, package: str | Path, precision: str = "double",
                 build_dir: str | Path | None = None):
        self.package = Path(package)
        self.manifest = json.loads((self.package / "manifest.json").read_text())
        self.precision = precision
        stem = "kernels" if precision == "double" else "kernels_float"
        source = self.package / f"{stem}.c"
        digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
        build = Path(build_dir) if build_dir else self.package.parent.parent / "build"
        build.mkdir(parents=True, exist_ok=True)
        lib = build / f"lib{self.manifest['robot']}_{stem}_{digest}.so"
        if not lib.exists():
            tmp = lib.with_suffix(".so.tmp")
            subprocess.run(["cc", *CFLAGS, "-o", str(tmp), str(source), "-lm"], check=True,
                           capture_output=True, text=True)
            tmp.rename(lib)
        self.lib = ctypes.CDLL(str(lib))
        self.real = ctypes.c_double if precision == "double" else ctypes.c_float
        self.dtype = np.float64 if precision == "double" else np.float32
        self.kernels = {k["name"]: k for k in self.manifest["kernels"]}
        self._fns: dict[str, ctypes._CFuncPtr] = {}

    def __call__(self, name: str, *args: np.ndarray) -> list[np.ndarray]:
        """Evaluate kernel ``name`` (with or without the robot prefix)."""
        full = name if name in self.kernels else f"{self.manifest['robot']}_{name}"
        k = self.kernels[full]
        fn = self._fns.get(full)
        if fn is None:
            fn = getattr(self.lib, full)
            fn.restype = ctypes.c_int
            self._fns[full] = fn
        real_p = ctypes.POINTER(self.real)
        ins = [np.ascontiguousarray(np.asarray(a, float).ravel(order="F"), self.dtype)
               for a in args]
        outs = [np.zeros(o["shape"][0] * o["shape"][1], self.dtype) for o in k["outputs"]]
        work = k["work"]
        arg = (real_p * max(1, work["arg"]))(*[a.ctypes.data_as(real_p) for a in ins])
        res = (real_p * max(1, work["res"]))(*[o.ctypes.data_as(real_p) for o in outs])
        iw = (ctypes.c_int * max(1, work["iw"]))()
        w = (self.real * max(1, work["w"]))()
        if fn(arg, res, iw, w, 0) != 0:
            raise RuntimeError(f"kernel {full} returned an error")
        return [o.reshape(spec["shape"], order="F").astype(np.float64)
                for o, spec in zip(outs, k["outputs"], strict=True)]
