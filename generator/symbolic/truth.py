"""The arm's true values, computed once from its spec: the standard inertial parameters
of every link and the true values of the uncertain lengths. The plant knows them; the
controller estimates them (a_d, a_k). Every stage that needs them reads them from here
(``Dynamics.truth``, ``RobotModel.truth``) instead of rebuilding them from the spec.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..floats import dot
from ..spec import RobotSpec
from .frames import exact
from .kinematics import Kinematics


def standard_parameters(spec: RobotSpec) -> np.ndarray:
    """n x 10 true standard parameters [m, h, I_o] about each link frame's origin.

    h = m c; I_o = I_c + m (c^T c 1 - c c^T) (parallel axis). The payload, a point
    mass known to the plant, is lumped into the last link (docs/controllers.md: m3, I3,
    lc3 include the payload).
    """
    out = np.zeros((spec.n, 10))
    for i, link in enumerate(spec.links):
        bodies = [(link.mass, np.array(link.com), np.array(link.inertia))]
        if spec.payload is not None and i == spec.n - 1 and spec.payload.mass > 0:
            bodies.append((spec.payload.mass, np.array(spec.payload.position), np.zeros((3, 3))))
        m, h, I_o = 0.0, np.zeros(3), np.zeros((3, 3))
        for mass, c, I_c in bodies:
            m += mass
            h += mass * c
            I_o += I_c + mass * (dot(c, c) * np.eye(3) - np.outer(c, c))
        out[i] = [m, *h, I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2]]
    return out


@dataclass(frozen=True)
class Truth:
    """What the plant knows of its own arm."""

    standard: np.ndarray  # n x 10 standard parameters [m, h, I_o] per link
    lengths: dict[sp.Symbol, float]  # each uncertain length's symbol: its true value
    A_K: np.ndarray  # the same values in the order of spec.uncertain (a_k's order)

    @property
    def exact_lengths(self) -> dict[sp.Symbol, sp.Expr]:
        """``lengths`` as exact rationals (the shortest decimal of each float)."""
        return {s: exact(v) for s, v in self.lengths.items()}


def true_values(spec: RobotSpec, kin: Kinematics) -> Truth:
    """The standard parameters and the uncertain lengths' true values of ``spec``."""
    values = spec.kinematic_values()
    lengths = {kin.lengths[name]: val for name, val in values.items()
               if name in spec.uncertain}
    return Truth(standard=standard_parameters(spec), lengths=lengths,
                 A_K=np.array([values[name] for name in spec.uncertain]))
