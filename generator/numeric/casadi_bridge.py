"""SymPy expressions -> CasADi SX, sharing every common subexpression.

SymPy trees share subtrees in memory; walking them with a memo keyed by the node
maps each distinct subexpression to one SX node, so the CasADi graph (and the C it
prints) is a DAG the size of the derivation, not of the printed tree.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import sympy as sp

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.exp: ca.exp, sp.log: ca.log,
    sp.tanh: ca.tanh, sp.Abs: ca.fabs, sp.sign: ca.sign, sp.asin: ca.asin,
    sp.acos: ca.acos, sp.atan: ca.atan,
}


class SympyToCasadi:
    """Translator with a memo; one instance per function keeps sharing maximal.

    ``trig`` maps a joint symbol q_i to SX nodes (cos q_i, sin q_i) given as inputs: then
    sin and cos of any sum of joint angles and constants are built by the angle-addition
    formulas from them, and the kernel calls no libm trig at all (the caller computes
    each sin q_i, cos q_i once per control step and shares them across kernels)."""

    def __init__(self, symbols: dict[sp.Symbol, ca.SX],
                 trig: dict[sp.Symbol, tuple[ca.SX, ca.SX]] | None = None):
        self.memo: dict[sp.Expr, ca.SX] = dict(symbols)
        self.trig = trig or {}

    def matrix(self, mat: sp.Matrix) -> ca.SX:
        """A SymPy matrix translated entry by entry (shared subtrees translated once)."""
        out = ca.SX.zeros(*mat.shape)
        for r in range(mat.shape[0]):
            for c in range(mat.shape[1]):
                out[r, c] = self(mat[r, c])
        return out

    def __call__(self, expr: sp.Expr) -> ca.SX:
        memo = self.memo
        if expr in memo:
            return memo[expr]
        # iterative post-order walk: deep trees must not hit Python's recursion limit
        stack = [(expr, False)]
        while stack:
            node, ready = stack.pop()
            if node in memo:
                continue
            if node.is_Number or node is sp.pi or isinstance(node, sp.NumberSymbol):
                memo[node] = ca.SX(float(node))
                continue
            if node.is_Symbol:
                raise KeyError(f"symbol {node} is not an input of this function")
            if self.trig and isinstance(node, (sp.sin, sp.cos)):
                cs = self._angle(node.args[0])
                if cs is not None:
                    memo[node] = cs[0] if isinstance(node, sp.cos) else cs[1]
                    continue
            if not ready:
                stack.append((node, True))
                stack.extend((arg, False) for arg in node.args if arg not in memo)
                continue
            memo[node] = self._combine(node, [memo[a] for a in node.args])
        return memo[expr]

    def _angle(self, arg: sp.Expr) -> tuple[ca.SX, ca.SX] | None:
        """(cos, sin) of arg = sum of +-k q_i and a constant, by angle addition; None
        when arg is anything else (then sin/cos are translated as calls)."""
        terms = []
        for t in sp.Add.make_args(arg):
            coeff, rest = t.as_coeff_Mul()
            if rest in self.trig and coeff.is_Integer and coeff != 0:
                terms.append((str(rest), int(coeff), rest))
            elif t.is_Number or t.is_NumberSymbol or (t.is_Mul and t.is_number):
                terms.append(("", 0, t))
            else:
                return None
        c, s = ca.SX(1.0), ca.SX(0.0)
        for _, k, t in sorted(terms, key=lambda x: (x[0], x[1])):
            if k == 0:
                tc, ts = ca.SX(float(sp.cos(t))), ca.SX(float(sp.sin(t)))
            else:
                tc, ts = self.trig[t]
                for _ in range(abs(k) - 1):  # cos/sin of k q from q
                    tc, ts = tc * self.trig[t][0] - ts * self.trig[t][1], \
                        ts * self.trig[t][0] + tc * self.trig[t][1]
                if k < 0:
                    ts = -ts
            c, s = c * tc - s * ts, s * tc + c * ts
        return c, s

    @staticmethod
    def _combine(node: sp.Expr, args: list) -> ca.SX:
        if node.is_Add:
            out = args[0]
            for a in args[1:]:
                out = out + a
            return out
        if node.is_Mul:
            out = args[0]
            for a in args[1:]:
                out = out * a
            return out
        if node.is_Pow:
            base, exponent = args
            e = node.args[1]
            if e == 2:
                return base * base
            if e == sp.Rational(1, 2):
                return ca.sqrt(base)
            if e == -1:
                return 1 / base
            if e.is_Integer and e > 0:
                out = base
                for _ in range(int(e) - 1):
                    out = out * base
                return out
            return base ** exponent
        if isinstance(node, sp.atan2):
            return ca.atan2(args[0], args[1])
        for fn, cfn in _UNARY.items():
            if isinstance(node, fn):
                return cfn(args[0])
        raise TypeError(f"cannot translate {type(node).__name__} to CasADi")


def to_casadi_function(name: str, inputs: Sequence[tuple[str, sp.Matrix]],
                       outputs: Sequence[tuple[str, sp.Matrix]], build=None) -> ca.Function:
    """One ``casadi.Function`` with named dense inputs and outputs.

    ``build(sx_inputs) -> sx_outputs`` replaces the translation of ``outputs`` (whose
    names and shapes still apply) when a kernel has a cheaper algorithm of its own."""
    sx_inputs, mapping = [], {}
    for in_name, symbols in inputs:
        sx = ca.SX.sym(in_name, symbols.shape[0], symbols.shape[1] if symbols.shape[0] else 1)
        for i, s in enumerate(symbols):
            mapping[s] = sx[i]
        sx_inputs.append(sx)
    names = [n for n, _ in inputs]
    trig = None
    if "q" in names and "cs" in names:  # cs = [cos q; sin q], see SympyToCasadi
        q_syms, cs = inputs[names.index("q")][1], sx_inputs[names.index("cs")]
        n = q_syms.shape[0]
        trig = {q_syms[i]: (cs[i], cs[n + i]) for i in range(n)}
    if build is not None:
        sx_outputs = [ca.densify(o) for o in build(sx_inputs, trig)]
        return ca.Function(name, sx_inputs, sx_outputs, [n for n, _ in inputs],
                           [n for n, _ in outputs], {"cse": True})
    tr = SympyToCasadi(mapping, trig)
    sx_outputs = [ca.densify(tr.matrix(mat)) for _, mat in outputs]
    return ca.Function(name, sx_inputs, sx_outputs, [n for n, _ in inputs],
                       [n for n, _ in outputs], {"cse": True})


def operation_counts(fn: ca.Function) -> dict[str, int]:
    """Counts of the elementary operations in an SX function's algorithm (after CSE)."""
    names = {ca.OP_ADD: "add", ca.OP_SUB: "add", ca.OP_MUL: "mul", ca.OP_DIV: "div",
             ca.OP_SQ: "mul", ca.OP_NEG: "neg", ca.OP_SQRT: "sqrt", ca.OP_SIN: "trig",
             ca.OP_COS: "trig", ca.OP_TAN: "trig", ca.OP_ATAN2: "trig", ca.OP_ATAN: "trig",
             ca.OP_SIGN: "sign", ca.OP_FABS: "fabs", ca.OP_TWICE: "add"}
    counts = {"mul": 0, "add": 0, "div": 0, "sqrt": 0, "trig": 0, "neg": 0, "sign": 0,
              "fabs": 0, "other": 0}
    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER}
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        if op in skip:
            continue
        counts[names.get(op, "other")] += 1
    return counts
