"""SymPy -> numpy source for plant.py, through SymEngine: its CSE (``symbolic.engine.cse``)
and a printer of its expressions as numpy text.

Each function body is batch-vectorised: inputs have shape (..., n), every symbol is
bound to a slice ``q[..., i]``, and elementwise numpy operations broadcast over the
leading axes.

Why a printer of our own: SymPy's NumPyPrinter asks the assumptions of every factor it
prints (to place minus signs), 8 of the 13 s of a 6-DOF arm's plant.py, and needs the
expressions converted back to SymPy first. This one prints SymEngine's few node kinds
directly. Terms and factors are sorted by their text, so the output does not depend on
the order SymEngine keeps them in.
"""

from __future__ import annotations

from dataclasses import dataclass

import symengine as se
import sympy as sp

from ..symbolic.engine import LazyMatrix, cse

_FUNCTIONS = {"sin": "np.sin", "cos": "np.cos", "tan": "np.tan", "sign": "np.sign",
              "Abs": "np.abs", "asin": "np.arcsin", "acos": "np.arccos",
              "atan": "np.arctan", "exp": "np.exp", "log": "np.log", "tanh": "np.tanh"}
_CONSTANTS = {"Pi": "np.pi", "Exp1": "np.e"}
# precedence of what a text is: a sum, a negated term, a product/quotient, a power, an atom
ADD, NEG, MUL, POW, ATOM = range(5)


def _paren(text: str, prec: int, least: int) -> str:
    return text if prec >= least else f"({text})"


def _number(e) -> tuple[str, int]:
    kind = type(e).__name__
    if kind == "RealDouble":
        v = float(e)
        return repr(v), (NEG if v < 0 or repr(v).startswith("-") else ATOM)
    num, den = (int(x) for x in e.get_num_den())
    text = str(num) if den == 1 else f"{num}/{den}"  # Python's / rounds p/q correctly
    return text, NEG if num < 0 else (ATOM if den == 1 else MUL)


def _negative(e) -> bool:
    """A term printed with a leading minus: a negative number or coefficient."""
    if e.is_Number:
        return float(e) < 0
    if type(e).__name__ == "Mul":
        return any(a.is_Number and float(a) < 0 for a in e.args)
    return False


def _denominator(den: list[tuple[str, int]]) -> str:
    if len(den) == 1:
        return _paren(*den[0], POW)
    return "(" + "*".join(_paren(t, p, POW) for t, p in sorted(den)) + ")"


def to_text(e) -> tuple[str, int]:
    """numpy text of a SymEngine expression, and its precedence."""
    kind = type(e).__name__
    if kind == "Symbol":
        return e.name, ATOM
    if e.is_Number:
        return _number(e)
    if kind in _CONSTANTS:
        return _CONSTANTS[kind], ATOM
    if kind == "Add":
        terms = sorted(((_negative(a), to_text(-a if _negative(a) else a)) for a in e.args),
                       key=lambda t: (t[0], t[1][0]))
        out = ""
        for neg, (text, prec) in terms:
            text = _paren(text, prec, MUL) if neg else _paren(text, prec, NEG)
            out += (" - " if neg else " + ") + text if out else ("-" if neg else "") + text
        return out, ADD
    if kind == "Mul":
        coef, num, den = 1, [], []
        for a in e.args:
            if a.is_Number:
                coef = a
            elif type(a).__name__ == "Pow" and a.args[1].is_Number and float(a.args[1]) < 0:
                den.append(to_text(a.args[0] ** (-a.args[1])))
            else:
                num.append(to_text(a))
        sign = ""
        if coef != 1:
            if coef == -1:
                sign = "-"
            else:
                num.insert(0, _number(coef) if float(coef) > 0 else _number(-coef))
                sign = "-" if float(coef) < 0 else ""
        # the coefficient first, then the factors in text order
        factors = num[:1] + sorted(num[1:]) if coef not in (1, -1) else sorted(num)
        text = "*".join(_paren(t, p, MUL + 1 if i else MUL) for i, (t, p) in
                        enumerate(factors)) or "1"
        if den:
            text = f"{text}/{_denominator(den)}"
        return (sign + text, NEG) if sign else (text, MUL)
    if kind == "Pow":
        base, exp = e.args
        b_text, b_prec = to_text(base)
        if exp == se.Rational(1, 2):
            return f"np.sqrt({b_text})", ATOM
        if exp.is_Number and float(exp) < 0:
            return f"1/{_denominator([to_text(base ** (-exp))])}", MUL
        e_text, e_prec = to_text(exp)
        return f"{_paren(b_text, b_prec, ATOM)}**{_paren(e_text, e_prec, ATOM)}", POW
    if kind in _FUNCTIONS:
        return f"{_FUNCTIONS[kind]}({', '.join(to_text(a)[0] for a in e.args)})", ATOM
    raise ValueError(f"no numpy form for SymEngine's {kind}: {e}")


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
    defaults = defaults or {}
    lines = []
    for arg, syms in inputs:
        if arg in defaults:
            lines.append(f"{arg} = {defaults[arg]} if {arg} is None else {arg}")
        lines.append(f"{arg} = np.asarray({arg}, dtype=float)")
        for i, s in enumerate(syms):
            lines.append(f"{s} = {arg}[..., {i}]")
    first = inputs[0][0]
    entries = output.entries() if isinstance(output, LazyMatrix) else list(output)
    replacements, reduced = cse(entries)
    for sym, expr in replacements:
        lines.append(f"{sym} = {to_text(expr)[0]}")
    rows, cols = output.shape
    shape = f"({rows},)" if vector else f"({rows}, {cols})"
    lines.append(f"out = np.zeros({first}.shape[:-1] + {shape})")
    for idx, expr in enumerate(reduced):
        if expr == 0:
            continue
        r, c = divmod(idx, cols)
        where = f"[..., {r}]" if vector else f"[..., {r}, {c}]"
        lines.append(f"out{where} = {to_text(expr)[0]}")
    lines.append("return out")
    body = "\n".join("    " + line for line in lines)
    args = tuple(f"{a}=None" if a in defaults else a for a, _ in inputs)
    return PyFunction(name=name, args=args, doc=doc, body=body)
