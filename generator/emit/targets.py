"""The three emission targets, each described once: what it is for, its scalar type,
the passes its text goes through, and the templates it fills.

- ``C_DOUBLE``: the host build (SIL, tests, benchmarks), intermediates as locals;
- ``C_FLOAT``: the C2000 build (docs/target.md): intermediates in the caller's static
  ``w[]`` (the C28x stack is small), and ``float_pass`` so no double arithmetic is
  left; the firmware is built on it;
- ``NUMPY``: ``plant.py``, the readable plant, printed from SymPy (never CasADi), so
  it is an independent path to the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import casadi as ca

from .c import float_pass, generate_c, header_pass, rename_pass


@dataclass(frozen=True)
class CTarget:
    name: str  # "double" | "float": the --precision word
    real: str  # the C type of a real
    suffix: str  # kernels{suffix}.c, controller{suffix}.c
    avoid_stack: bool  # CasADi: intermediates in w[] (True) or as locals (False)
    passes: tuple[Callable[[str], str], ...]  # on CasADi's text, in order
    cos: str
    sin: str
    templates: tuple[str, ...]  # filled per target
    firmware: bool  # the firmware is built on this target
    symbol: str  # inserted after the robot's prefix in exported names: "" or "float_"
    # cos/sin from the controller's own routine (generator/emit/trig.py), the same bits on
    # every target, instead of the platform's libm
    portable_trig: bool = False

    def kernel_prefix(self, robot: str) -> str:
        """What this build's kernel functions are called: <robot>_mass, <robot>_float_mass."""
        return f"{robot}_{self.symbol}"

    def controller_prefix(self, robot: str) -> str:
        """What this build's controller API is called: <robot>_ctrl_init and <robot>_real,
        <robot>_float_ctrl_init and <robot>_float_real (both builds fit one program)."""
        return f"{robot}_{self.symbol}".rstrip("_")

    def emit(self, functions: Iterable[ca.Function], basename: str, prefix: str,
             docs: dict[str, str] | None = None) -> tuple[str, str]:
        """CasADi C (source, header) for ``functions``, through this target's passes;
        the files are ``basename + suffix``; ``docs``: a comment per function (by its
        double-build name) for the header."""
        functions = list(functions)
        source, header = generate_c(functions, basename, prefix, self.avoid_stack)
        if self.suffix:
            source = source.replace(f'#include "{basename}.h"',
                                    f'#include "{basename}{self.suffix}.h"')
        for apply in self.passes:
            source, header = apply(source), apply(header)
        docs = dict(docs or {})
        if self.symbol:
            names = [fn.name()[len(prefix) + 1:] for fn in functions]
            new = f"{prefix}_{self.symbol}"
            source, header = (rename_pass(t, f"{prefix}_", new, names) for t in (source, header))
            docs = {rename_pass(k, f"{prefix}_", new, names): rename_pass(v, f"{prefix}_", new,
                                                                          names)
                    for k, v in docs.items()}
        guard = f"{prefix}_{basename}{self.suffix}_H".upper()
        return source, header_pass(header, guard, self.real, docs)


C_DOUBLE = CTarget("double", "double", "", False, (), "cos", "sin",
                   ("controller.c.j2", "controller.h.j2"), False, "")
C_FLOAT = CTarget("float", "float", "_float", True, (float_pass,), "cosf", "sinf",
                  ("controller.c.j2", "controller.h.j2"), True, "float_", portable_trig=True)
C_TARGETS = {t.name: t for t in (C_DOUBLE, C_FLOAT)}


@dataclass(frozen=True)
class PythonTarget:
    name: str
    dtype: str
    template: str


NUMPY = PythonTarget("numpy", "float64", "plant.py.j2")


def c_targets(precision: str) -> list[CTarget]:
    """The C targets of ``--precision`` double | float | both."""
    return [t for t in (C_DOUBLE, C_FLOAT) if precision in (t.name, "both")]
