"""generated/ is the same on every machine: codegen run with another BLAS kernel than
this machine's (OpenBLAS's SSE3 Prescott kernel, which every x86-64 runs) writes the
committed PUMA 560 package byte for byte. The PUMA is the arm this caught: its
regrouped inertias were chosen on last-bit BLAS rounding, and its parallel-axis terms
were BLAS dot products (generator/floats.py)."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest
from conftest import ROOT


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"),
                    reason="OPENBLAS_CORETYPE names x86-64 kernels")
@pytest.mark.pinned
def test_another_blas_kernel_writes_the_same_package():
    env = {**os.environ, "OPENBLAS_CORETYPE": "Prescott"}
    res = subprocess.run([sys.executable, "-m", "generator.cli", str(ROOT / "robots" /
                                                                     "puma560.yaml"),
                          "--check", "--out", str(ROOT / "generated" / "puma560")],
                         env=env, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
