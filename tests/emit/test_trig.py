"""The float controller's own cos and sin (generator/emit/trig.py): accurate, and the
same bits whatever compiler or optimisation builds it."""

from __future__ import annotations

import re
import shutil
import subprocess
from fractions import Fraction as Fr

import numpy as np
import pytest
from conftest import ROOT

from generator.emit.trig import c_exact, coefficients, pio2_parts, sincos_c

HARNESS = """
#include <stdint.h>
#include <stdio.h>
#include <string.h>
typedef float real;
static real abs_(real x) { return x < (real)0 ? -x : x; }
%s
int main(void) {
  float x, s, c;
  uint32_t u, bs, bc;
  while (fread(&u, 4, 1, stdin) == 1) {
    memcpy(&x, &u, 4);
    sincos_(x, &s, &c);
    memcpy(&bs, &s, 4);
    memcpy(&bc, &c, 4);
    fwrite(&bs, 4, 1, stdout);
    fwrite(&bc, 4, 1, stdout);
  }
  return 0;
}
"""


def _points() -> np.ndarray:
    rng = np.random.default_rng(3)
    k = np.arange(-40, 41)
    near = np.concatenate([k * np.pi / 4 + d for d in (0.0, 1e-7, -1e-7, 1e-3)])
    # the floats nearest the multiples of pi/2 and their neighbours: the hardest
    # reductions (r tiny, all of x cancelled)
    nearest = (np.arange(-4096, 4097) * (np.pi / 2)).astype(np.float32)
    near = np.concatenate([near, nearest, np.nextafter(nearest, np.float32(np.inf)),
                           np.nextafter(nearest, np.float32(-np.inf))])
    return np.concatenate([rng.uniform(-7, 7, 40000), rng.uniform(-6434, 6434, 20000),
                           near, [0.0, -0.0, 1e-30, -1e-30, 1e-8, 3.0, 100.0, -100.0]]
                          ).astype(np.float32)


def _run(compiler: str, flags: list[str], tmp_path, x: np.ndarray) -> np.ndarray:
    src = tmp_path / "trig.c"
    src.write_text(HARNESS % sincos_c())
    exe = tmp_path / f"trig_{compiler}_{'_'.join(f.strip('-') for f in flags)}"
    subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Wdouble-promotion",
                    "-Wconversion", "-Werror", *flags, "-o", str(exe), str(src)], check=True)
    out = subprocess.run([str(exe)], input=x.tobytes(), capture_output=True, check=True).stdout
    return np.frombuffer(out, np.float32).reshape(-1, 2)


def _ulps(got: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """|got - exact| in units of the float spacing at the exact value."""
    spacing = np.spacing(np.abs(exact).astype(np.float32)).astype(np.float64)
    return np.abs(got.astype(np.float64) - exact) / spacing


def test_within_two_ulp_of_the_exact_values(tmp_path):
    x = _points()
    sc = _run("cc", ["-O2", "-ffp-contract=off"], tmp_path, x)
    xd = x.astype(np.float64)
    # the exact values, to double precision (far finer than a float's ulp)
    assert _ulps(sc[:, 0], np.sin(xd)).max() <= 2.0
    assert _ulps(sc[:, 1], np.cos(xd)).max() <= 2.0
    # and the sign of zero and the quadrants: sin(-x) = -sin(x), cos(-x) = cos(x)
    neg = _run("cc", ["-O2", "-ffp-contract=off"], tmp_path, -x)
    assert np.array_equal(neg[:, 0], -sc[:, 0]) and np.array_equal(neg[:, 1], sc[:, 1])


def test_the_same_bits_from_every_compiler_and_optimisation(tmp_path):
    x = _points()
    ref = _run("cc", ["-O0"], tmp_path, x)
    builds = [("cc", ["-O2", "-ffp-contract=off"]), ("cc", ["-O3", "-ffp-contract=off"]),
              ("cc", ["-O2", "-march=native", "-ffp-contract=off"])]
    if shutil.which("clang"):
        builds.append(("clang", ["-O2", "-ffp-contract=off"]))
    for compiler, flags in builds:
        got = _run(compiler, flags, tmp_path, x)
        assert got.tobytes() == ref.tobytes(), (compiler, flags)


def test_non_finite_and_huge_inputs_give_nan(tmp_path):
    x = np.array([np.inf, -np.inf, np.nan, 2e9, -3e38], np.float32)
    assert np.isnan(_run("cc", ["-O2"], tmp_path, x)).all()


def test_the_constants_are_exact_binary_fractions():
    """pi/2 = P1 + P2 + P3 to far below a float's rounding, P1 and P2 of 12 bits; each
    coefficient is the float nearest its Taylor term; the C text of each is its value."""
    p1, p2, p3, p4 = pio2_parts()
    pio2 = Fr("1.5707963267948966192313216916397514420985846996875529")
    assert abs(p1 + p2 + p3 + p4 - pio2) < Fr(1, 2**58)
    for p in (p1, p2, p3):
        scaled = p * 2 ** (12 - 1 - (p.numerator.bit_length() - p.denominator.bit_length()))
        assert scaled.denominator == 1 and scaled.numerator < 2**12
    sin, cos = coefficients()
    assert float(sin[1]) == float(np.float32(-1 / 6)) and float(cos[2]) == float(
        np.float32(1 / 24))
    for value in (p1, p2, p3, p4, *sin, *cos):
        text = re.sub(r"(\d+)", r"Fr(\1)", c_exact(value).replace("(real)", ""))
        assert eval(text, {"Fr": Fr}) == value  # noqa: S307
    with pytest.raises(ValueError):
        c_exact(Fr(1, 3))
    assert ROOT.is_dir()
