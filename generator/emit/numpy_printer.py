"""SymPy -> numpy source for plant.py: the numpy code printer per target, with CSE
(SymEngine's, ``symbolic.engine.cse``).

Each function body is batch-vectorised: inputs have shape (..., n), every symbol is
bound to a slice ``q[..., i]``, and elementwise numpy operations broadcast over the
leading axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from ..symbolic.engine import cse


class _Printer(NumPyPrinter):
    def _module_format(self, fqn: str, register: bool = True) -> str:
        return "np." + fqn.split(".")[-1] if fqn.startswith("numpy.") else fqn


@dataclass(frozen=True)
class PyFunction:
    name: str
    args: tuple[str, ...]
    doc: str
    body: str  # indented lines, ending with a return


def print_function(name: str, doc: str, inputs: list[tuple[str, sp.Matrix]],
                   output: sp.Matrix, vector: bool, defaults: dict[str, str] | None = None
                   ) -> PyFunction:
    """A numpy function computing ``output`` from the named input vectors.

    ``defaults`` maps an argument to the module-level name it defaults to (``None`` in
    the signature, so no array is shared as a mutable default).
    """
    printer = _Printer({"fully_qualified_modules": True})
    defaults = defaults or {}
    lines = []
    for arg, syms in inputs:
        if arg in defaults:
            lines.append(f"{arg} = {defaults[arg]} if {arg} is None else {arg}")
        lines.append(f"{arg} = np.asarray({arg}, dtype=float)")
        for i, s in enumerate(syms):
            lines.append(f"{s} = {arg}[..., {i}]")
    first = inputs[0][0]
    entries = list(output)
    replacements, reduced = cse(entries, [s for _, syms in inputs for s in syms])
    for sym, expr in replacements:
        lines.append(f"{sym} = {printer.doprint(expr)}")
    rows, cols = output.shape
    shape = f"({rows},)" if vector else f"({rows}, {cols})"
    lines.append(f"out = np.zeros({first}.shape[:-1] + {shape})")
    for idx, expr in enumerate(reduced):
        if expr == 0:
            continue
        r, c = divmod(idx, cols)
        where = f"[..., {r}]" if vector else f"[..., {r}, {c}]"
        lines.append(f"out{where} = {printer.doprint(expr)}")
    lines.append("return out")
    body = "\n".join("    " + line for line in lines)
    args = tuple(f"{a}=None" if a in defaults else a for a, _ in inputs)
    return PyFunction(name=name, args=args, doc=doc, body=body)
