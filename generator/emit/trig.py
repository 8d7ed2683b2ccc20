"""cos and sin for the float controller in C that gives the same bits on every IEEE-754
single-precision target: the host's SIL build, the host firmware, an Arm Cortex-M4F and
the C2000 (whose libm and TMU each round differently).

x = k pi/2 + r: k = round(x 2/pi), r = (((x - k P1) - k P2) - k P3) - k P4 with pi/2 =
P1 + P2 + P3 + P4 split so that P1, P2 and P3 carry 12 significant bits (each k Pi is
exact for |k| < 2^12, |x| < 6434 rad) and P4 the rest to a float's precision; then
sin r and cos r by their Taylor series to r^9 and r^10 on |r| <= pi/4 (the first terms
left out, r^11/11! and r^12/12!, are below 2e-9 there, under a float's half ulp),
Horner in float, and the quadrant k mod 4. Every constant is a ratio of integers that
is exact in binary (a float's own value), so the compiler rounds nothing, whatever its
evaluation method. Built without fused multiply-adds (-ffp-contract=off), the result
is the same bits everywhere; accuracy (tested against the host's double libm,
tests/emit/test_trig.py): within 2 ulp for |x| < 6434 rad.
"""

from __future__ import annotations

from fractions import Fraction as Fr

import numpy as np
import sympy as sp

PART_BITS = 12
SIN_TERMS = 5  # r, r^3, ..., r^9
COS_TERMS = 6  # 1, r^2, ..., r^10


def _dyadic(value: Fr, bits: int, truncate: bool) -> Fr:
    """``value`` to ``bits`` significant binary digits (truncated, or to nearest)."""
    e = value.numerator.bit_length() - value.denominator.bit_length()
    scale = Fr(2) ** (bits - 1 - e)
    scaled = value * scale
    m = scaled.numerator // scaled.denominator if truncate else round(scaled)
    return Fr(m) / scale


def pio2_parts() -> tuple[Fr, ...]:
    """P1 + P2 + P3 + P4 = pi/2 to about 60 bits: P1, P2, P3 of PART_BITS bits (so k Pi
    is exact for |k| < 2^PART_BITS), P4 to a float's 24."""
    rest = Fr(str(sp.N(sp.pi / 2, 60)))
    parts = []
    for _ in range(3):
        parts.append(_dyadic(rest, PART_BITS, truncate=True))
        rest -= parts[-1]
    parts.append(_dyadic(rest, 24, truncate=False))
    return tuple(parts)


def float_of(value: Fr) -> Fr:
    """The float32 nearest ``value``, as an exact fraction."""
    return Fr(float(np.float32(float(value))))


def c_exact(value: Fr) -> str:
    """A binary fraction as C text that every compiler evaluates exactly: integers,
    and a power-of-two denominator as a product of factors of at most 2^16."""
    if value.denominator & (value.denominator - 1):
        raise ValueError(f"{value} is not a binary fraction")
    num = f"(real){value.numerator}" if value.numerator >= 0 else \
        f"-(real){-value.numerator}"
    d = value.denominator.bit_length() - 1
    factors = []
    while d > 0:
        step = min(16, d)
        factors.append(f"(real){2 ** step}")
        d -= step
    if not factors:
        return num
    den = factors[0] if len(factors) == 1 else "(" + " * ".join(factors) + ")"
    return f"{num} / {den}"


def coefficients() -> tuple[list[Fr], list[Fr]]:
    """Taylor coefficients (as floats) of sin r / r and cos r in powers of r^2."""
    sin = [float_of(Fr((-1) ** k, sp.factorial(2 * k + 1))) for k in range(SIN_TERMS)]
    cos = [float_of(Fr((-1) ** k, sp.factorial(2 * k))) for k in range(COS_TERMS)]
    return sin, cos


def _horner(names: list[str], z: str) -> str:
    text = names[-1]
    for c in reversed(names[:-1]):
        text = f"{c} + {z} * ({text})"
    return text


def sincos_c(name: str = "sincos_") -> str:
    """The C of ``static void name(real x, real* s, real* c)`` and its constants."""
    p1, p2, p3, p4 = (float_of(p) for p in pio2_parts())
    two_over_pi = float_of(Fr(str(sp.N(2 / sp.pi, 60))))
    sin, cos = coefficients()
    consts = [("TRIG_2_PI", two_over_pi, "2/pi"),
              ("TRIG_P1", p1, "pi/2 = P1 + P2 + P3 + P4"), ("TRIG_P2", p2, ""),
              ("TRIG_P3", p3, ""), ("TRIG_P4", p4, "")]
    consts += [(f"TRIG_S{2 * k + 1}", v, f"(-1)^{k} / {2 * k + 1}!")
               for k, v in enumerate(sin) if k]
    consts += [(f"TRIG_C{2 * k}", v, f"(-1)^{k} / {2 * k}!") for k, v in enumerate(cos) if k]
    table = "\n".join(f"static const real {n} = {c_exact(v)};" + (f" /* {d} */" if d else "")
                       for n, v, d in consts)
    s_names = [f"TRIG_S{2 * k + 1}" for k in range(1, SIN_TERMS)]
    c_names = [f"TRIG_C{2 * k}" for k in range(1, COS_TERMS)]
    return f"""/* sin x and cos x with the same bits on every IEEE-754 float target (no libm, whose
 * rounding differs between the host, newlib and the C2000's TMU): x = k pi/2 + r with
 * pi/2 in four parts (k P1, k P2, k P3 exact for |k| < 2^{PART_BITS}), |r| <= pi/4, the
 * Taylor series of sin r to r^9 and cos r to r^10, and the quadrant k mod 4. Within
 * 2 ulp for |x| < 6434 rad; NaN for a non-finite x or |x| >= 1e9. Every constant is
 * a binary fraction, exact in any evaluation; built without fused multiply-adds
 * (-ffp-contract=off). */
{table}

static void {name}(real x, real* s, real* c) {{
  real k, r, r2, sr, cr;
  int32_t q;
  if (!(abs_(x) < (real)1000000000)) {{
    *s = *c = (x - x) / (x - x); /* NaN: inf - inf, or 0 / 0 for a huge finite x */
    return;
  }}
  k = (real)(int32_t)(x * TRIG_2_PI + (x < (real)0 ? -(real)1 : (real)1) / (real)2);
  r = (((x - k * TRIG_P1) - k * TRIG_P2) - k * TRIG_P3) - k * TRIG_P4;
  r2 = r * r;
  sr = r + (r * r2) * ({_horner(s_names, "r2")});
  cr = (real)1 + r2 * ({_horner(c_names, "r2")});
  q = (int32_t)k & 3;
  if (q == 0) {{
    *s = sr;
    *c = cr;
  }} else if (q == 1) {{
    *s = cr;
    *c = -sr;
  }} else if (q == 2) {{
    *s = -sr;
    *c = -cr;
  }} else {{
    *s = -cr;
    *c = sr;
  }}
}}
"""
