"""SymEngine does the heavy symbolic algebra (generator.symbolic.engine); SymPy is the
reference. The same recursion run in both must give the same functions, the
conversions must keep every expression, and SymEngine's CSE must rebuild what it was
given."""

from __future__ import annotations

import numpy as np
import pytest
import symengine as se
import sympy as sp
from conftest import ROOT, planar_spec_text

from generator.emit.numpy_printer import to_text
from generator.spec import load_spec, parse_spec
from generator.symbolic.dynamics import derive_dynamics
from generator.symbolic.engine import ToEngine, ToSympy, cse
from generator.symbolic.kinematics import derive_kinematics

FIELDS = ("Y_full", "M", "C", "G", "tau", "tau_id")


def _values(dyn, fields, point):
    out = {}
    for name in fields:
        expr = getattr(dyn, name)
        out[name] = np.array(expr.xreplace(point), dtype=float)
    out["kinetic"] = float(dyn.kinetic.xreplace(point))
    return out


SPECS = {
    "scara4": lambda: load_spec(ROOT / "robots" / "scara4.yaml"),
    # prismatic joint, offsets, friction: more of the recursion's branches
    "planar_RPR": lambda: parse_spec(planar_spec_text("RPR", [0.4, 0.3, 0.2], [2, 1.5, 1],
                                                      friction=0.2)),
}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_symengine_recursion_equals_sympy(name):
    """Y_full, M, C, G, tau, tau_id and T from the SymEngine recursion equal SymPy's
    (the reference run of the same formulas) at random states and lengths."""
    spec = SPECS[name]()
    kin = derive_kinematics(spec)
    fast, ref = derive_dynamics(spec, kin), derive_dynamics(spec, kin, engine=False)
    symbols = sorted(set().union(*(getattr(d, f).free_symbols for f in (*FIELDS, "kinetic")
                                   for d in (fast, ref))), key=str)
    assert symbols, "nothing symbolic to compare"
    rng = np.random.default_rng(7)
    for _ in range(5):
        point = {s: sp.Float(rng.uniform(-2, 2)) for s in symbols}
        a, b = _values(fast, FIELDS, point), _values(ref, FIELDS, point)
        for key in b:
            scale = max(1.0, float(np.max(np.abs(b[key]))))
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-12 * scale,
                                       err_msg=f"{name}: {key}")


def test_conversions_round_trip():
    x, y = sp.symbols("x y", real=True)
    exprs = [sp.Rational(-7, 3) * x ** 2 + sp.pi * sp.sin(x + y),
             sp.Float(0.1) * sp.cos(y) * sp.sign(x) - sp.sqrt(2) * y / 5,
             x ** sp.Rational(1, 2) + sp.exp(y) - sp.Abs(x), sp.Integer(0), sp.Integer(-1)]
    into, back = ToEngine(), ToSympy([x, y])
    for e in exprs:
        again = back(into(e))
        assert again == e, (e, again)
        assert again.free_symbols <= {x, y}  # the caller's symbols, real=True kept
        assert all(s.is_real for s in again.free_symbols)


def test_conversion_names_what_it_cannot_convert():
    x = sp.Symbol("x", real=True)
    with pytest.raises(ValueError, match="symbol x is not one of the model's"):
        ToSympy([])(ToEngine()(x))
    with pytest.raises(ValueError, match="no SymEngine form for SymPy's"):
        ToEngine()(sp.besselj(0, x))


def test_cse_rebuilds_what_it_was_given():
    """Substituting the replacements back into the reduced expressions gives the
    originals (numerically, on the SCARA's Coriolis matrix), and plant.py's printer
    prints each piece as numpy text with the same value."""
    spec = load_spec(ROOT / "robots" / "scara4.yaml")
    kin = derive_kinematics(spec)
    C = derive_dynamics(spec, kin).C
    entries = list(C)
    inputs = [*kin.q, *kin.q_dot]
    replacements, reduced = cse(entries)
    assert replacements, "nothing shared: CSE was not exercised"
    rng = np.random.default_rng(1)
    for _ in range(3):
        env = {s.name: rng.uniform(-2, 2) for s in inputs}
        printed = dict(env)
        for sym, expr in replacements:
            env[sym.name] = float(expr.subs({se.Symbol(k): v for k, v in env.items()}))
            printed[sym.name] = eval(to_text(expr)[0], {"np": np}, printed)
        got = [float(e.subs({se.Symbol(k): v for k, v in env.items()})) for e in reduced]
        text = [eval(to_text(e)[0], {"np": np}, printed) for e in reduced]
        want = [float(e.xreplace({s: env[s.name] for s in inputs})) for e in entries]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(text, want, rtol=1e-12, atol=1e-14)


def test_numpy_text_of_tricky_expressions():
    """Signs, quotients, powers and rationals print to numpy text of the same value."""
    x, y, z = se.symbols("x y z")
    exprs = [x - y, -2 * x * y, 1 / (x + y), x ** -2, se.sqrt(x), x ** se.Rational(3, 2),
             -se.Rational(1, 3) * x, 2.5 - x, -(x + y), x / (y * z), -x / (y + z) ** 2,
             se.Rational(2, 7) * x / (y * se.cos(z)), (-x) ** 3, 1 / se.sqrt(x + y),
             x - se.Rational(5, 3), -1.25e-17 * x * y + 3, se.sign(x) * 0.3 - se.Abs(y),
             se.pi * x / 2, (x + y) ** (-3) * z, x ** (y + 1), -(x - y) * (y - z) / (x + z)]
    env = {"x": 1.3, "y": 0.7, "z": -0.4}
    for e in exprs:
        text, _ = to_text(e)
        want = float(e.subs({se.Symbol(k): v for k, v in env.items()}))
        assert abs(eval(text, {"np": np}, dict(env)) - want) <= 1e-14 * max(1, abs(want)), \
            (str(e), text)


def _expressions():
    """Random SymEngine expressions over x, y, z: sums, products, quotients, integer and
    half powers, trigonometry, signs, with integer, rational and float constants of
    either sign (what the model's expressions are made of)."""
    from hypothesis import strategies as st

    x, y, z = se.symbols("x y z")
    leaves = st.one_of(
        st.sampled_from([x, y, z]),
        st.integers(-7, 7).map(se.Integer),
        st.tuples(st.integers(-9, 9), st.integers(1, 9)).map(lambda t: se.Rational(*t)),
        st.floats(-3, 3, allow_nan=False).map(se.RealDouble))

    def extend(inner):
        return st.one_of(
            st.tuples(inner, inner).map(lambda t: t[0] + t[1]),
            st.tuples(inner, inner).map(lambda t: t[0] - t[1]),
            st.tuples(inner, inner).map(lambda t: t[0] * t[1]),
            st.tuples(inner, inner).map(lambda t: t[0] / (t[1] ** 2 + 1)),
            st.tuples(inner, st.integers(-3, 3)).map(lambda t: (t[0] ** 2 + 1) ** t[1]),
            inner.map(lambda e: se.sqrt(e ** 2 + 1)),
            inner.map(se.sin), inner.map(se.cos), inner.map(se.sign), inner.map(lambda e: -e))
    return st.recursive(leaves, extend, max_leaves=10)


# hypothesis warns that the recursive strategy's repr is large: it is, and harmless
@pytest.mark.filterwarnings("ignore::hypothesis.errors.HypothesisWarning")
def test_numpy_text_of_random_expressions():
    """Whatever SymEngine builds from the model's node kinds, plant.py's printer writes
    numpy text of the same value (hypothesis, 300 expressions)."""
    from hypothesis import HealthCheck, given, settings

    env = {"x": 0.7, "y": -1.3, "z": 2.1}
    args = [se.Symbol(k) for k in env]

    @settings(max_examples=300, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow])
    @given(_expressions())
    def check(base):
        # each expression also negated and scaled, so signed coefficients stand alone too
        for e in (base, -base, se.Rational(-2, 3) * base, -3 * base):
            # the truth: SymEngine's own numeric evaluation of the expression
            want = float(se.Lambdify(args, [e])(list(env.values()))[0])
            if not np.isfinite(want) or abs(want) > 1e12:
                continue  # not a number the model would print
            text, _ = to_text(e)
            with np.errstate(all="ignore"):
                got = eval(text, {"np": np}, dict(env))  # noqa: S307 (our own printed text)
            assert abs(got - want) <= 1e-12 * max(1.0, abs(want)), (str(e), text)

    check()
