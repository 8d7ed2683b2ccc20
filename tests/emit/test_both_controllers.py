"""The double and the float controller of one package fit one program: controller.h and
controller_float.h in one translation unit, both built and linked into one executable
that runs each (their APIs are <robot>_ctrl_* and <robot>_float_ctrl_*)."""

from __future__ import annotations

import subprocess

import pytest
from conftest import ROOT

from contract.native import build

PKG = ROOT / "generated" / "planar3"

MAIN = r"""
#include <stdio.h>
#include <string.h>
#include "controller.h"
#include "controller_float.h"

static planar3_ctrl_t d;
static planar3_float_ctrl_t f;
static planar3_ctrl_config_t dc;
static planar3_float_ctrl_config_t fc;

int main(void) {
  int i;
  const double x0[3] = {0.1, 0.05, 0.3};
  double q[3] = {0.3, -0.5, 0.8}, zero[3] = {0, 0, 0}, tau[3];
  float qf[3] = {0.3f, -0.5f, 0.8f}, zf[3] = {0, 0, 0}, tf[3], xf[3];
  memset(&dc, 0, sizeof dc);
  memset(&fc, 0, sizeof fc);
  dc.kind = fc.kind = PLANAR3_CTRL_RV;
  dc.ts = 0.005; fc.ts = 0.005f;
  dc.alpha = 10; fc.alpha = 10.0f;
  dc.cond_max = 1e4; fc.cond_max = 1e4f;
  dc.damping = 0.01; fc.damping = 0.01f;
  for (i = 0; i < 3; ++i) {
    dc.K[i * 4] = 0.1; fc.K[i * 4] = 0.1f;
    dc.W[i * 4] = 1; fc.W[i * 4] = 1.0f;
    dc.a_k0[i] = 0.1; fc.a_k0[i] = 0.1f;
    dc.a_k_min[i] = -1e30; dc.a_k_max[i] = 1e30;
    fc.a_k_min[i] = -1e30f; fc.a_k_max[i] = 1e30f;
    dc.tau_max[i] = 2; fc.tau_max[i] = 2.0f;
    xf[i] = (float)x0[i];
  }
  for (i = 0; i < 9; ++i) {
    dc.a_d_min[i] = -1e30; dc.a_d_max[i] = 1e30;
    fc.a_d_min[i] = -1e30f; fc.a_d_max[i] = 1e30f;
  }
  if (planar3_ctrl_init(&d, &dc) || planar3_float_ctrl_init(&f, &fc)) return 3;
  (void)planar3_ctrl_step(&d, 0.0, q, zero, x0, zero, x0, zero, zero, tau);
  (void)planar3_float_ctrl_step(&f, 0.0f, qf, zf, xf, zf, xf, zf, zf, tf);
  printf("%u %u %.6g %.6g\n", (unsigned)planar3_ctrl_sizeof_state(),
         (unsigned)planar3_float_ctrl_sizeof_state(), tau[0], (double)tf[0]);
  return 0;
}
"""


def test_double_and_float_controllers_link_into_one_program(tmp_path):
    main = tmp_path / "both.c"
    main.write_text(MAIN)
    sources = [main] + [PKG / f for f in ("controller.c", "controller_float.c", "kernels.c",
                                          "kernels_float.c")]
    exe = build(sources, tmp_path / "b", "both", include=[PKG], executable=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stdout + out.stderr
    size_d, size_f, tau_d, tau_f = out.stdout.split()
    assert int(size_d) > int(size_f)  # doubles and floats: two different states
    # the same law in both precisions: the same torque to float rounding
    assert float(tau_f) == pytest.approx(float(tau_d), rel=1e-5, abs=1e-7)
