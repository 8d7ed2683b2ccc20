"""SymEngine for the heavy symbolic algebra of stage 2, SymPy for everything around it.

The Newton-Euler recursions that build Y_full, M, C and G are dense products of 6 x 6
matrices of trigonometric polynomials. In SymPy every intermediate Add and Mul asks
its assumptions of its whole subtree, so the cost grows with the size of what is
already built (11 s of the PUMA 560's 28 s). SymEngine (a C++ core with SymPy's data
model) does the same canonicalising arithmetic in 0.05 s. The recursion formulas stay
``generator.spatial``'s, shared with SymPy and CasADi; only the scalar type differs,
and the test suite runs the SymPy recursion as the reference (tests/symbolic).

The results come back as SymPy expressions over the project's own symbols (real=True),
through a converter that visits each shared subexpression once, and only when they are
read as SymPy (``LazyMatrix``): codegen itself prints and compiles from SymEngine and SX.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import symengine as se
import sympy as sp

from ..spatial import Algebra


class SymEngineAlgebra(Algebra):
    half = se.Rational(1, 2)

    def matrix(self, rows):
        return se.Matrix(rows)

    def zeros(self, rows, cols):
        return se.zeros(rows, cols)

    def eye(self, size):
        return se.eye(size)

    def blocks(self, a, b, c, d):
        return a.row_join(b).col_join(c.row_join(d))

    def mul(self, a, b):
        return a * b


SYMENGINE = SymEngineAlgebra()

# the functions and constants the model uses, by class name: (SymPy's, SymEngine's)
FUNCTIONS = {name: (getattr(sp, name), getattr(se, name))
             for name in ("sin", "cos", "tan", "sign", "Abs", "asin", "acos", "atan", "exp",
                          "log", "tanh")}
CONSTANTS = {"Pi": (sp.pi, se.pi), "Exp1": (sp.E, se.E)}
_NUMBERS = {"Zero": sp.Integer(0), "One": sp.Integer(1), "NegativeOne": sp.Integer(-1),
            "Half": sp.Rational(1, 2)}  # SymEngine's singleton numbers


class ToEngine:
    """SymPy -> SymEngine (symbols keep their names, not their assumptions), memoised
    per node: ``symengine.sympify`` walks every shared subtree again, 7 s on the PUMA's
    plant.py where this takes a fraction of one."""

    def __init__(self):
        self.memo: dict[sp.Basic, Any] = {}
        self.symbols: dict[str, sp.Symbol] = {}  # every SymPy symbol met, by name

    def __call__(self, e: sp.Basic):
        hit = self.memo.get(e)
        if hit is not None:
            return hit
        if e.is_Symbol:
            out = se.Symbol(e.name)
            self.symbols[e.name] = e
        elif e.is_Integer:
            out = se.Integer(int(e))
        elif e.is_Rational:
            out = se.Rational(int(e.p), int(e.q))
        elif e.is_Float:
            out = se.RealDouble(float(e))
        elif e.is_Add:
            out = se.Add(*[self(a) for a in e.args])
        elif e.is_Mul:
            out = se.Mul(*[self(a) for a in e.args])
        elif e.is_Pow:
            out = se.Pow(self(e.base), self(e.exp))
        elif type(e).__name__ in CONSTANTS:
            out = CONSTANTS[type(e).__name__][1]
        elif type(e).__name__ in FUNCTIONS:
            out = FUNCTIONS[type(e).__name__][1](*[self(a) for a in e.args])
        else:
            raise ValueError(f"no SymEngine form for SymPy's {type(e).__name__}: {e}")
        self.memo[e] = out
        return out

    def matrix(self, m: sp.Matrix) -> se.DenseMatrix:
        return se.Matrix([[self(x) for x in row] for row in m.tolist()])


def to_engine(m: sp.Matrix) -> se.DenseMatrix:
    """A SymPy matrix as a SymEngine one."""
    return ToEngine().matrix(m)


class ToSympy:
    """SymEngine -> SymPy over the caller's symbols (by name), memoised per node: the
    recursions' results share subtrees, which a plain tree walk would visit again and
    again."""

    def __init__(self, symbols: Iterable[sp.Symbol]):
        self.symbols = {s.name: s for s in symbols}
        self.memo: dict[Any, sp.Expr] = {}

    def __call__(self, e) -> sp.Expr:
        hit = self.memo.get(e)
        if hit is not None:
            return hit
        kind = type(e).__name__
        if kind == "Symbol":
            out = self.symbols.get(e.name)
            if out is None:
                raise ValueError(f"symbol {e.name} is not one of the model's")
        elif kind == "Integer":
            out = sp.Integer(int(e))
        elif kind == "Rational":
            num, den = e.get_num_den()
            out = sp.Rational(int(num), int(den))
        elif kind == "RealDouble":
            out = sp.Float(float(e))
        elif kind in CONSTANTS:
            out = CONSTANTS[kind][0]
        elif kind in _NUMBERS:
            out = _NUMBERS[kind]
        elif kind == "Add":
            out = sp.Add(*[self(a) for a in e.args])
        elif kind == "Mul":
            out = sp.Mul(*[self(a) for a in e.args])
        elif kind == "Pow":
            base, exp = e.args
            out = sp.Pow(self(base), self(exp))
        elif kind in FUNCTIONS:
            out = FUNCTIONS[kind][0](*[self(a) for a in e.args])
        else:
            raise ValueError(f"no SymPy form for SymEngine's {kind}: {e}")
        self.memo[e] = out
        return out

    def matrix(self, m) -> sp.Matrix:
        return sp.Matrix(*m.shape, [self(e) for e in m])  # row-major, as both iterate


class LazyMatrix:
    """A matrix derived in SymEngine whose SymPy form is built only when it is first read:
    the PUMA's C takes 0.8 s to convert (a 7-DOF arm's 2.2 s), and codegen itself never
    reads it (its kernel is built in SX, plant.py is printed from SymEngine); tests and
    ``codegen verify`` do. Reads like the SymPy matrix where the pipeline reads it: its
    shape, entries, iteration."""

    def __init__(self, engine, back: ToSympy | None):
        self.engine = engine  # SymEngine DenseMatrix (or SymPy when back is None)
        self._back = back
        self._sympy: sp.Matrix | None = None if back is not None else engine

    @property
    def shape(self) -> tuple[int, int]:
        return self.engine.shape

    def sympy(self) -> sp.Matrix:
        if self._sympy is None:
            self._sympy = self._back.matrix(self.engine)
        return self._sympy

    def plus(self, other: sp.Matrix) -> LazyMatrix:
        """self + other (a small SymPy matrix), still unconverted."""
        if self._back is None:
            return LazyMatrix(self.engine + other, None)
        into = ToEngine()
        total = self.engine + into.matrix(other)
        self._back.symbols.update(into.symbols)
        return LazyMatrix(total, self._back)

    def engine_matrix(self) -> se.DenseMatrix:
        """The matrix in SymEngine (converted when it was built in SymPy)."""
        return self.engine if self._back is not None else ToEngine().matrix(self.engine)

    def entries(self) -> list:
        """Row-major entries in SymEngine (or SymPy for a SymPy-built matrix)."""
        return list(self.engine)

    def __getitem__(self, key):
        return self.sympy()[key]

    def __iter__(self):
        return iter(self.sympy())


def as_sympy(m) -> sp.Matrix:
    """The SymPy matrix of ``m`` (a SymPy matrix or a LazyMatrix)."""
    return m.sympy() if isinstance(m, LazyMatrix) else m


def matmul(A: sp.Matrix, B: sp.Matrix) -> sp.Matrix:
    """A B of SymPy matrices, multiplied in SymEngine (SymPy's product of a regressor and
    a parameter vector asks assumptions of every partial sum: seconds on a 7-DOF arm)."""
    into = ToEngine()
    product = into.matrix(A) * into.matrix(B)
    return ToSympy(into.symbols.values()).matrix(product)


def substitute(m: sp.Matrix, values: dict) -> sp.Matrix:
    """``m.xreplace(values)`` (symbols to symbols or numbers), in SymEngine: SymPy's
    xreplace walks the tree without sharing, 10 s for a 7-DOF chain's regressor."""
    if not values:
        return m
    into = ToEngine()
    engine = into.matrix(m)
    subs = {into(k): into(v) for k, v in values.items()}
    return ToSympy(into.symbols.values()).matrix(engine.subs(subs))


def cse(exprs: list) -> tuple[list[tuple[Any, Any]], list[Any]]:
    """SymEngine's common-subexpression elimination of SymPy (or SymEngine) expressions:
    replacements (x0, x1, ... with their SymEngine values) and the reduced SymEngine
    expressions, as ``sympy.cse`` gives them (which took 6 of the 7 s of the PUMA's
    plant.py)."""
    into = ToEngine()
    replacements, reduced = se.cse([e if isinstance(e, se.Basic) else into(e) for e in exprs])
    return list(replacements), list(reduced)
