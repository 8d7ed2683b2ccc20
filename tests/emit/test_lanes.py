"""kernels_lanes.c's printer (generator/emit/lanes.py) against CasADi's own C: a function
with every operation the printer knows, CasADi's C and the lane C compiled into one
library, each lane equal to CasADi's scalar result bit for bit (ordinary values and
zeros of either sign, infinities, NaN, out-of-domain arguments), in the AVX2 build and
in the baseline one; a function with an operation the printer does not know gets no
lane version."""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import pytest

from contract.native import build
from generator.emit.c import generate_c
from generator.emit.lanes import LANES, lane_body, lanes_source


def _every_op() -> ca.Function:
    x, y, s = ca.SX.sym("x", 3), ca.SX.sym("y", 3), ca.SX.sym("s")
    a, b, c = x[0], y[0], x[1] * y[2] - s
    outs = [a + b, a - b, a * b, a / b, -a, a**2, 2 * a, 1 / b, ca.sqrt(a), ca.fabs(b),
            ca.sin(a), ca.cos(b), ca.tan(c), ca.asin(a), ca.acos(b), ca.atan(c),
            ca.atan2(a, b), ca.exp(b), ca.log(a), a**b, c**3, a * c, b / c,
            a < b, a <= b, a == b, a != b, ca.logic_not(a), ca.logic_and(a, b),
            ca.logic_or(b, c), ca.if_else(a < b, c, a * s), x[2], 0.1 * s + 1e-300, ca.sign(c)]
    return ca.Function("lanes_probe", [x, y, s], [ca.vertcat(*outs[:20]),
                                                  ca.vertcat(*outs[20:])])


SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, -2.5, 3.0, 1e-310, -1e308, np.inf, -np.inf, np.nan]


def _library(tmp_path, fn: ca.Function, *flags: str):
    scalar, _ = generate_c([fn], "probe", "probe")
    lanes, names = lanes_source([fn], "probe", "test")
    assert names == [fn.name()]
    (tmp_path / "probe.c").write_text(scalar.replace('#include "probe.h"\n', ""))
    (tmp_path / "probe_lanes.c").write_text(lanes)
    return ctypes.CDLL(str(build([tmp_path / "probe.c", tmp_path / "probe_lanes.c"],
                                 tmp_path, "probe", flags=flags, strict=True)))


def _inputs(rng, rows: int) -> list[np.ndarray]:
    draw = lambda k: np.where(rng.random((rows, k)) < 0.3,  # noqa: E731
                              rng.choice(SPECIAL, (rows, k)), rng.normal(0, 2, (rows, k)))
    return [draw(3), draw(3), draw(1)]


def _scalar(lib, fn, ins) -> list[np.ndarray]:
    P = ctypes.POINTER(ctypes.c_double)
    outs = [np.empty((len(ins[0]), fn.nnz_out(o))) for o in range(fn.n_out())]
    w = (ctypes.c_double * max(1, fn.sz_w()))()
    iw = (ctypes.c_int * max(1, fn.sz_iw()))()
    for r in range(len(ins[0])):
        row = [np.ascontiguousarray(a[r]) for a in ins]
        arg = (P * max(fn.sz_arg(), len(ins)))(*[a.ctypes.data_as(P) for a in row])
        res = (P * max(fn.sz_res(), len(outs)))(*[o[r].ctypes.data_as(P) for o in outs])
        assert getattr(lib, fn.name())(arg, res, iw, w, 0) == 0
    return outs


def _lanes(lib, fn, ins) -> list[np.ndarray]:
    P = ctypes.POINTER(ctypes.c_double)
    rows = len(ins[0])
    outs = [np.empty((rows, fn.nnz_out(o))) for o in range(fn.n_out())]
    for r in range(0, rows, LANES):
        blocks = [np.ascontiguousarray(a[r:r + LANES].T) for a in ins]  # (nnz, LANES)
        res_blocks = [np.empty((fn.nnz_out(o), LANES)) for o in range(fn.n_out())]
        arg = (P * len(blocks))(*[b.ctypes.data_as(P) for b in blocks])
        res = (P * len(res_blocks))(*[b.ctypes.data_as(P) for b in res_blocks])
        getattr(lib, f"{fn.name()}_lanes")(arg, res)
        for o, b in zip(outs, res_blocks, strict=True):
            o[r:r + LANES] = b.T
    return outs


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    nan = np.isnan(a)
    return bool(np.array_equal(nan, np.isnan(b)) and np.array_equal(
        a[~nan].view(np.int64), b[~nan].view(np.int64)))


@pytest.mark.parametrize("flags", [(), ("-DLANES_NO_CLONES",)], ids=["clones", "baseline"])
def test_every_lane_is_casadis_scalar_result_bit_for_bit(tmp_path, flags):
    fn = _every_op()
    used = {fn.instruction_id(k) for k in range(fn.n_instructions())}
    assert len(used) >= 30  # the probe reaches (almost) every operation of the printer
    lib = _library(tmp_path, fn, *flags)
    assert lib.probe_lanes_width() == LANES
    ins = _inputs(np.random.default_rng(4), 400)
    for got, want in zip(_lanes(lib, fn, ins), _scalar(lib, fn, ins), strict=True):
        for j in range(want.shape[1]):
            assert _same_bits(got[:, j], want[:, j]), j
    # the inputs did reach the special cases the scalar C treats on its own
    assert np.isnan(_scalar(lib, fn, ins)[0]).any() and np.isinf(_scalar(lib, fn, ins)[0]).any()


def test_an_operation_without_a_lane_form_gets_no_lane_kernel():
    x = ca.SX.sym("x")
    assert lane_body(ca.Function("f", [x], [ca.erf(x)]), "p") is None
    assert lane_body(ca.Function("f", [x], [ca.fmin(x, 1)]), "p") is None
    assert lane_body(ca.Function("f", [x], [ca.sparsify(ca.vertcat(x, 0))]), "p") is None
    assert lane_body(ca.Function("f", [x], [x * 2.0]), "p") is not None
    text, names = lanes_source([ca.Function("f", [x], [ca.erf(x)])], "p", "test")
    assert names == [] and "p_lanes_width" in text
