"""How the plant integrates one control period: which of the package's Runge-Kutta
methods, in how many steps (docs/controllers.md, "The plant").

The methods are the contract's table (``contract.integration``); which of them a
package has is what its manifest states (``plant_step.parts``, each entry with its
order and stages).
"""

from __future__ import annotations

import math

from contract import integration
from contract.integration import BY_ORDER, usable_methods

from ..package import Package

# the sensors at t = 0: a step of length zero (RK4, once), which leaves the state as it is
ZERO_STEP = (4, 1)


def plant_substeps(ts: float, order: int = 4, stiff: float | None = None) -> int:
    """Steps per period of the method of ``order``: the fewest with h = ts / N within its
    max_step (RK4: 10 at 5 ms, 2 at 1 kHz, 1 from 2 kHz up) and within ``stiff``, the
    longest step the package's friction allows (its manifest's plant_step.stiff_max_step,
    as its plant_step.c holds it); the period is split evenly so the torque stays held."""
    longest = BY_ORDER[order].max_step if stiff is None else min(BY_ORDER[order].max_step,
                                                                 stiff)
    return max(1, math.ceil(ts / longest - 1e-9))


def stated_methods(pkg: Package) -> dict[int, int]:
    """{order: stages} of the methods the package's plant step has (RK4 always)."""
    return integration.stated_methods(pkg.manifest["plant_step"])


def plant_integration(pkg: Package, ts: float) -> tuple[int, int]:
    """(order, substeps) of the plant over one period: of RK4 in steps <= 0.5 ms,
    Dormand and Prince's fifth-order method in steps <= 1.25 ms and Butcher's sixth-order
    method in steps <= 2.5 ms (each at least as accurate as RK4 at its rule;
    tests/runner/loop/test_plant_integration.py), the one with the fewest forward-dynamics
    evaluations per period, the lower order on a tie. The higher orders only for a
    package that has their kernels and a plant without Coulomb friction: sign(q_dot) is
    discontinuous, so a high order buys nothing and the shorter step resolves the
    velocity's sign changes more finely."""
    methods = usable_methods(pkg.manifest["plant_step"])
    stiff = pkg.manifest["plant_step"].get("stiff_max_step")
    order = min(methods, key=lambda o: (methods[o] * plant_substeps(ts, o, stiff), o))
    return order, plant_substeps(ts, order, stiff)
