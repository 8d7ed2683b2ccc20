"""The ``<robot>_ctrl_*`` API of controller.h (or controller_float.h) through ctypes: the
one binding of the compiled controller, which SIL, the C loop's checks, the benchmarks
and ``hil_runner.model``'s controller object all step. Laid out from ``manifest.json``
and checked against the C's own ``sizeof``."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError
from .build import build_library

_CTYPE = {"int32_t": ctypes.c_int32, "uint16_t": ctypes.c_uint16, "uint32_t": ctypes.c_uint32}


def _struct(name: str, fields: list[dict], real, head: list | None = None):
    layout = list(head or [])
    for f in fields:
        base = real if f["ctype"] == "real" else _CTYPE[f["ctype"]]
        layout.append((f["name"], base * max(1, f["count"]) if f["array"] else base))
    return type(name, (ctypes.Structure,), {"_fields_": layout})


def controller_prefix(pkg: Package, precision: str) -> str:
    """<prefix>_ctrl_init, <prefix>_real of the ``precision`` build (manifest
    controller.prefix)."""
    return pkg.manifest["controller"]["prefix"][precision]


class Controller:
    """ctypes binding of ``<robot>_ctrl_*`` in the ``precision`` build."""

    def __init__(self, pkg: Package, precision: str = "double", build_dir: Path | None = None):
        stem = "controller" if precision == "double" else "controller_float"
        kern = "kernels" if precision == "double" else "kernels_float"
        self.pkg, self.precision = pkg, precision
        self.lib = ctypes.CDLL(str(build_library(pkg, [f"{stem}.c", f"{kern}.c"],
                                                 f"ctrl_{precision}", build_dir)))
        self.real = ctypes.c_double if precision == "double" else ctypes.c_float
        self.dtype = np.float64 if precision == "double" else np.float32
        layout = pkg.manifest["controller"]
        self.Config = _struct("Config", layout["config_fields"], self.real)
        self.State = _struct("State", layout["state_fields"], self.real,
                             head=[("cfg", self.Config)])
        lib, r = self.lib, self.prefix
        getattr(lib, f"{r}_ctrl_sizeof_config").restype = ctypes.c_uint32
        getattr(lib, f"{r}_ctrl_sizeof_state").restype = ctypes.c_uint32
        size_cfg = getattr(lib, f"{r}_ctrl_sizeof_config")()
        if size_cfg != ctypes.sizeof(self.Config):
            raise RunnerError(f"controller config layout mismatch ({size_cfg} vs "
                              f"{ctypes.sizeof(self.Config)} bytes): regenerate the package")
        self._buf = ctypes.create_string_buffer(getattr(lib, f"{r}_ctrl_sizeof_state")())
        self.state = self.State.from_buffer(self._buf)
        real_p = ctypes.POINTER(self.real)
        self._init = getattr(lib, f"{r}_ctrl_init")
        self._init.restype = ctypes.c_uint16
        self._step = getattr(lib, f"{r}_ctrl_step")
        self._step.restype = ctypes.c_uint16
        self._step.argtypes = [ctypes.c_void_p, self.real] + [real_p] * 8
        self._reset = getattr(lib, f"{r}_ctrl_reset")
        self._io = [np.zeros(k, self.dtype) for k in (pkg.n, pkg.n, pkg.m, pkg.m, pkg.m, pkg.m,
                                                      pkg.m, pkg.n)]
        self._ptrs = [a.ctypes.data_as(real_p) for a in self._io]
        self._views: dict[str, np.ndarray] = {}
        self._snap: np.ndarray | None = None
        self._ref = ctypes.byref(self._buf)

    @property
    def name(self) -> str:
        return self.pkg.name

    @property
    def prefix(self) -> str:
        """The C names of this build's API: <robot> (double), <robot>_float (float)."""
        return controller_prefix(self.pkg, self.precision)

    def init(self, config) -> int:
        """Load a ``ControllerConfig``; returns the C's flags (0, or FAULT_CONFIG)."""
        cfg = self.Config()
        for fname, _ in self.Config._fields_:
            value = getattr(config, fname)
            slot = getattr(cfg, fname)
            if isinstance(slot, ctypes.Array):
                flat = np.asarray(value, dtype=float).ravel(order="F")
                for i, v in enumerate(flat):
                    slot[i] = v
            else:
                setattr(cfg, fname, type(slot)(value) if isinstance(slot, int) else float(value))
        return int(self._init(ctypes.byref(self._buf), ctypes.byref(cfg)))

    def reset(self) -> None:
        self._reset(ctypes.byref(self._buf))

    def step(self, t: float, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d) -> tuple[np.ndarray,
                                                                                   int]:
        """tau and the flags of this step."""
        io = self._io
        io[0][:], io[1][:], io[2][:], io[3][:] = q, q_dot, x, x_dot
        io[4][:], io[5][:], io[6][:] = x_d, x_dot_d, x_ddot_d
        flags = self._step(self._ref, t, *self._ptrs)
        return io[7].astype(np.float64), int(flags)

    def snapshot(self) -> np.ndarray:
        """[a_d_hat, a_k_hat, s]: adjacent in the state struct, so one view serves."""
        if self._snap is None:
            p, nk, n = len(self.pkg.a_d_names), len(self.pkg.a_k_names), self.pkg.n
            start = ctypes.addressof(self.state) + self.State.a_d_hat.offset
            self._snap = np.ctypeslib.as_array((self.real * (p + nk + n)).from_address(start))
        return self._snap

    def read(self, name: str) -> np.ndarray:
        """A readable state field (a_d_hat, a_k_hat, s, q_dot_r, ...), a live view."""
        view = self._views.get(name)
        if view is None:
            field = getattr(self.state, name)
            if not isinstance(field, ctypes.Array):
                return field  # int for the integer fields, float for cond
            view = self._views[name] = np.ctypeslib.as_array(field)
        return view
