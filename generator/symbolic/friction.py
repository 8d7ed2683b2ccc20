"""The friction of a spec's joint, one formula for the symbolic model, the numeric
samples of the base-parameter search and verify's independent truth:

    F_i = viscous_i q_dot_i + coulomb_i s(q_dot_i) + offset_i,

s = sign, or tanh(q_dot / coulomb_width) where the spec gives a width (a Coulomb
friction that passes through zero smoothly, as real joints' near rest: sign(q_dot)
there describes neither a joint that sticks nor one that creeps). Each term is linear
in its coefficient, so each is one column of the regressor Y_d and one base parameter
(fv_i, fc_i, fo_i) where the spec has it.
"""

from __future__ import annotations

import sympy as sp

TERMS = ("fv", "fc", "fo")  # the friction parameters' stems: viscous, Coulomb, offset


def coulomb_shape(x, width: float, lib=sp):
    """s(x) of the Coulomb term with ``lib``'s functions (sympy, numpy or casadi, which
    all have sign and tanh)."""
    if width > 0:
        return lib.tanh(x / (sp.Float(width) if lib is sp else width))
    return lib.sign(x)


def has_offset(link) -> bool:
    return link.torque_offset is not None
