"""verify's float check is relative to each kernel's own scale (no absolute floor): an
arm whose values are all tiny is measured at its own scale, so a float build that loses
them to underflow fails; an output that is zero but for rounding, beside a large one, is
measured against the large one's scale instead of its own rounding."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

from generator.verify.check import FLOAT_BOUND, RELATIVE_FLOOR, output_scales


def _kernel(*outputs: float):
    """A one-input kernel (q) with outputs ``c * q`` for each c, as verify samples it."""
    q = ca.SX.sym("q", 2)
    fn = ca.Function("k", [q], [c * q for c in outputs])
    return fn, SimpleNamespace(inputs=[("q", q)], outputs=[(f"y{i}", None)
                                                           for i in range(len(outputs))])


def test_a_tiny_kernel_is_measured_at_its_own_scale():
    fn, k = _kernel(1e-300)
    (scale,) = output_scales(fn, k)
    assert 1e-301 < scale < 1e-299
    # a float build whose result underflowed to 0 is a relative error of 1: it fails
    ref = np.array([1e-300 * 2.0, 1e-300])
    assert np.max(np.abs(0.0 - ref)) / scale > FLOAT_BOUND


def test_an_output_of_rounding_is_floored_at_the_kernels_scale():
    fn, k = _kernel(3.0, 1e-17)
    big, small = output_scales(fn, k)
    assert small == RELATIVE_FLOOR * big and 1 < big < 10
