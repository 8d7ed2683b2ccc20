"""The package's plant step over one control period through ctypes (c/plant.c over the
package's plant_step.c): the one binding of the compiled plant, for SIL, the PIL/HIL
plant and ``hil_runner.model``."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from contract.integration import MAX_PERIOD

from ..package import Package, RunnerError
from .build import build_library

PLANT_SOURCE = Path(__file__).resolve().parent / "c" / "plant.c"


def plant_cflags(pkg: Package) -> list[str]:
    """The flags c/plant.c is built with for ``pkg``: its robot name."""
    return [f"-DROBOT={pkg.name}"]


class PlantStep:
    """The plant over one period ``ts``, bound when built (c/plant.c: the package's
    ``<robot>_plant_advance``, which steps the method ``plant_integration`` names, then
    reads x and x_dot), by ctypes; ``payload_delta``: kg added to the spec's payload (a
    sweep sets it per run)."""

    def __init__(self, pkg: Package, ts: float, build_dir: Path | None = None,
                 payload_delta: float = 0.0):
        self.ts = float(ts)
        self.lib = ctypes.CDLL(str(build_library(
            pkg, ["plant_step.c"], "plant", build_dir, extra_cflags=plant_cflags(pkg),
            extra_sources=[PLANT_SOURCE])))
        self.fn = self.lib.sil_plant
        self.fn.restype = ctypes.c_int32
        self.n, m = pkg.n, pkg.m
        self.payload_delta = float(payload_delta)
        self.next, self.x, self.x_dot = np.zeros(2 * self.n), np.zeros(m), np.zeros(m)
        self.state, self.tau, self.method = np.zeros(2 * self.n), np.zeros(self.n), np.zeros(2)
        dp = ctypes.POINTER(ctypes.c_double)
        self._ptrs = [a.ctypes.data_as(dp) for a in (self.state, self.tau)]
        self._outs = [a.ctypes.data_as(dp) for a in (self.next, self.x, self.x_dot,
                                                     self.method)]

    def _step(self, state: np.ndarray, tau, h: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self.state[:], self.tau[:] = state, tau
        if self.fn(*self._ptrs, ctypes.c_double(h), ctypes.c_double(self.payload_delta),
                   *self._outs):
            raise RunnerError(f"plant: a period of {h:g} s is not one the plant steps "
                              f"(0 to {MAX_PERIOD:g} s)")
        return self.next.copy(), self.x.copy(), self.x_dot.copy()

    def taken(self) -> tuple[int, int]:
        """(order, steps) of the method the last period took (the C's own choice)."""
        return int(self.method[0]), int(self.method[1])

    def __call__(self, state: np.ndarray, tau: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """state after one period under constant tau, and the task x, x_dot there."""
        return self._step(state, tau, self.ts)

    def sense(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x, x_dot of ``state`` (a step of length zero)."""
        return self._step(state, 0.0, 0.0)
