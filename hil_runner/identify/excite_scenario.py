"""The scenario file ``hil-run excite`` writes: the base scenario's text with the
designed excitation as its trajectory, started on q_d(0), and the base's gains frozen as
numbers (excite.py designs the motion)."""

from __future__ import annotations

import numpy as np

from ..scenario import Scenario
from .excite import Design


def scenario_text(base: Scenario, d: Design, name: str, periods: int,
                  hold: bool = False) -> str:
    """The base scenario's text with the design as its trajectory, started on q_d(0),
    running ``periods`` periods, and the base's gains frozen as numbers: normalised
    gains (``gains: auto``) would be resolved again on the new motion, and the base's
    are the ones known to track on this arm; Gamma_d 0 if ``hold`` (excite.py's
    docstring)."""
    from dataclasses import replace

    from ..scenario.tuning import gains_block, replace_section

    configs, heading = base.configs, f"{base.name}'s, as numbers"
    if hold:
        configs = {k: replace(c, Gamma_d=np.zeros_like(np.asarray(c.Gamma_d, float)))
                   if c.Gamma_d is not None else c for k, c in configs.items()}
        heading += "; Gamma_d 0 (--hold-estimates): the dynamic estimates held"
    tr = d.trajectory
    text = base.path.read_text(encoding="utf-8")
    blocks = {
        "name": f"name: {name}\n",
        "description": f"description: identification excitation about {base.name}'s start "
                       f"({tr.harmonics} harmonics of {1 / tr.period:g} Hz, criterion "
                       f"{d.criterion})\n",
        "duration": f"duration: {periods * tr.period!r}   # s: {periods} periods\n",
        "trajectory": "trajectory:   # q_d(t) = center + sum_k sine_k sin(k w t) + cosine_k "
                      "cos(k w t), x_d = fk(q_d)\n" + "\n".join(tr.as_yaml()) + "\n",
        "initial_state": "initial_state:   # on q_d(0), moving with it\n  q: ik\n"
                         "  q_dot: track\n",
        "gains": gains_block(configs, heading),
    }
    # the base's opening comments describe the base: dropped
    lines = text.splitlines(keepends=True)
    first = next((i for i, ln in enumerate(lines) if ln[:1].isalpha()), len(lines))
    text = "".join(lines[first:])
    for key, block in blocks.items():
        text = replace_section(text, key, block)
    head = (f"# An excitation for identification about {base.name}'s start pose, written "
            f"by hil-run excite\n# (the base parameters' condition: {d.base.condition:.3g} "
            f"on {base.name}'s circle, {d.realised.condition:.3g} here)\n")
    return head + text
