"""The plant's explicit Runge-Kutta methods: one table that the generator prints into
each package (plant.py's ``step`` and plant_step.c's stage loops, in exact fractions)
and the runner chooses from (the steps per period, docs/controllers.md "The plant").

A package states which methods it has in its manifest (``plant_step.parts``, each with
its order and stages), and the runner chooses among them. ``MAX_STEP`` is the longest
step each method may take in a closed loop: at it each is at least as accurate as RK4
at 0.5 ms
(tests/runner/loop/test_plant_integration.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction as Fr


@dataclass(frozen=True)
class Method:
    """An explicit Runge-Kutta method of the plant: its order, the manifest part and C
    function suffix it is emitted as, its tableau and where the tableau comes from."""

    order: int
    part: str
    A: tuple[tuple[Fr, ...], ...]
    b: tuple[Fr, ...]
    source: str
    max_step: float  # s: the longest step a closed loop takes with it

    @property
    def stages(self) -> int:
        return len(self.b)


RK4 = Method(4, "substep", ((), (Fr(1, 2),), (Fr(0), Fr(1, 2)), (Fr(0), Fr(0), Fr(1))),
             (Fr(1, 6), Fr(1, 3), Fr(1, 3), Fr(1, 6)), "the classical fourth-order method", 5e-4)

# Dormand and Prince's order-5 solution (J. R. Dormand, P. J. Prince, "A family of
# embedded Runge-Kutta formulae", J. Comput. Appl. Math. 6, 1980), without its seventh,
# error-estimating stage: six forward dynamics per step, the fewest an order-5 method
# can have
DORMAND_PRINCE5 = Method(
    5, "substep_rk5",
    ((), (Fr(1, 5),), (Fr(3, 40), Fr(9, 40)), (Fr(44, 45), Fr(-56, 15), Fr(32, 9)),
     (Fr(19372, 6561), Fr(-25360, 2187), Fr(64448, 6561), Fr(-212, 729)),
     (Fr(9017, 3168), Fr(-355, 33), Fr(46732, 5247), Fr(49, 176), Fr(-5103, 18656))),
    (Fr(35, 384), Fr(0), Fr(500, 1113), Fr(125, 192), Fr(-2187, 6784), Fr(11, 84)),
    "Dormand and Prince's fifth-order solution (1980)", 1.25e-3)

# Butcher's seven-stage method of order 6 (J. C. Butcher, "On Runge-Kutta processes of
# high order", J. Austral. Math. Soc. 4, 1964; the tableau as in his "Numerical Methods
# for Ordinary Differential Equations", 2008, sec. 32)
BUTCHER6 = Method(
    6, "substep_rk6",
    ((), (Fr(1, 3),), (Fr(0), Fr(2, 3)), (Fr(1, 12), Fr(1, 3), Fr(-1, 12)),
     (Fr(-1, 16), Fr(9, 8), Fr(-3, 16), Fr(-3, 8)),
     (Fr(0), Fr(9, 8), Fr(-3, 8), Fr(-3, 4), Fr(1, 2)),
     (Fr(9, 44), Fr(-9, 11), Fr(63, 44), Fr(18, 11), Fr(0), Fr(-16, 11))),
    (Fr(11, 120), Fr(0), Fr(27, 40), Fr(27, 40), Fr(-4, 15), Fr(-4, 15), Fr(11, 120)),
    "Butcher's sixth-order method (1964)", 2.5e-3)

METHODS: tuple[Method, ...] = (RK4, DORMAND_PRINCE5, BUTCHER6)

BY_ORDER = {m.order: m for m in METHODS}
# s: the longest period one call of a package's <robot>_plant_advance takes (an FMU's
# communication step at most; 2e6 RK4 steps)
MAX_PERIOD = 1000.0
BY_PART = {m.part: m for m in METHODS}


def stated_methods(plant_step: dict) -> dict[int, int]:
    """{order: stages} of the methods a package's plant step (its manifest entry) states
    (RK4 always)."""
    out = {4: RK4.stages}
    for part, entry in plant_step["parts"].items():
        method = BY_PART.get(part)
        if method is not None and isinstance(entry, dict) and entry.get("order") == method.order:
            out[method.order] = int(entry.get("stages", method.stages))
    return out


def usable_methods(plant_step: dict) -> dict[int, int]:
    """The stated methods a closed loop may use: the higher orders only for a plant
    without Coulomb friction (sign(q_dot) is discontinuous: a high order buys nothing,
    and the shorter step resolves the velocity's sign changes more finely)."""
    methods = stated_methods(plant_step)
    return {4: methods[4]} if plant_step["coulomb_friction"] else methods
