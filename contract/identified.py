"""identified.yaml (``hil-run identify``) and calibrated.yaml (``hil-run calibrate``):
the file format the runner writes, and the runner (a scenario's initial estimates) and
the generator (``codegen --identified``) read.

Both files name the arm they were fitted for (its robot name and spec hash, so that a
file of another arm or another version of its spec is refused), and hold one mapping of
parameters by name, each ``{value: x, std: s}``: ``a_d`` (identify) or ``a_k``
(calibrate); identify adds ``std_bootstrap``, the spread over fits to time blocks
drawn with replacement, which does not assume the model right. identify's PC-WLS fits
also hold ``standard``: one physically consistent set of link parameters, by name,
which codegen --identified writes into a spec.
"""

from __future__ import annotations

import math
from typing import Any

ROBOT, SPEC = "robot", "spec_sha256"
WRITERS = {"a_d": "hil-run identify", "a_k": "hil-run calibrate"}  # the mapping, its tool
STANDARD = "standard"
BOOTSTRAP = "std_bootstrap"


def header(robot: str, spec_sha256: str) -> list[str]:
    """The lines that name the arm a file was fitted for."""
    return [f"{ROBOT}: {robot}", f"{SPEC}: {spec_sha256}"]


def entry(value: float, std: float, bootstrap: float | None = None) -> str:
    """One parameter's value (shortest round trip) and standard deviation (and, where
    given, the block bootstrap's: ``std_bootstrap``)."""
    extra = f", {BOOTSTRAP}: {float(bootstrap):.6g}" if bootstrap is not None else ""
    return f"{{value: {float(value)!r}, std: {float(std):.6g}{extra}}}"


def fitted_for(data: Any, robot: str, spec_sha256: str) -> bool:
    """Whether a loaded file names this arm and this spec."""
    return isinstance(data, dict) and data.get(ROBOT) == robot and \
        data.get(SPEC) == spec_sha256


def value(item: Any) -> float | None:
    """A parameter's value, from ``{value: x, ...}`` or a bare number; None when it is no
    finite number."""
    v = item.get("value") if isinstance(item, dict) else item
    if not isinstance(v, int | float) or isinstance(v, bool):
        return None
    try:
        f = float(v)
    except OverflowError:  # an integer past a double's range
        return None
    return f if math.isfinite(f) else None
