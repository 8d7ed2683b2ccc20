"""The generated package as a deliverable: it builds on its own (make, cmake), its
example runs, its double and float kernels share one image and one translation unit,
and it knows its spec (verify needs no --spec and never advises overwriting it)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import pytest
from conftest import ROOT, SHIPPED

CODEGEN = [sys.executable, "-m", "generator.cli"]
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion",
          "-Wdouble-promotion", "-Wfloat-conversion", "-Werror"]


def _copy(name, tmp_path):
    out = tmp_path / name
    shutil.copytree(ROOT / "generated" / name, out)
    return out


def _largest_error(stdout: str) -> float:
    m = re.search(r"largest task error ([0-9.e+-]+)", stdout)
    assert m, stdout
    return float(m.group(1))


@pytest.mark.parametrize("name", SHIPPED)
def test_package_builds_with_make_and_runs_its_example(name, tmp_path):
    pkg = _copy(name, tmp_path)
    subprocess.run(["make", "-s", "-C", str(pkg), f"CFLAGS={' '.join(STRICT)}"], check=True,
                   capture_output=True, text=True)
    run = subprocess.run([str(pkg / "build" / "example")], capture_output=True, text=True,
                         check=True)
    # exact parameters, no adaptation: the error stays small (float controller)
    assert _largest_error(run.stdout) < 1e-3, run.stdout
    assert "latched flags 0x0000" in run.stdout


def test_package_builds_with_cmake(tmp_path):
    if shutil.which("cmake") is None:
        pytest.skip("cmake not installed")
    pkg = _copy("planar3", tmp_path)
    build = tmp_path / "cmake-build"
    subprocess.run(["cmake", "-S", str(pkg), "-B", str(build)], check=True,
                   capture_output=True)
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True)
    run = subprocess.run([str(build / "example")], capture_output=True, text=True, check=True)
    assert _largest_error(run.stdout) < 1e-3


MIXED = r"""
#include <math.h>
#include <stdio.h>
#include "kernels.h"
#include "kernels_float.h"
#include "kernels.h"   /* guarded: twice is harmless */
int main(void) {
  double q[N], cs[2 * N], Md[N * N]; float qf[N], csf[2 * N], Mf[N * N];
  const double* ad[SZ]; double* rd[SZ]; int iw[SZ]; double wd[SZW];
  const float* af[SZ]; float* rf[SZ]; float wf[SZW];
  double worst = 0.0, scale = 0.0; int i;
  for (i = 0; i < N; ++i) {
    q[i] = 0.3 + 0.2 * i; cs[i] = cos(q[i]); cs[N + i] = sin(q[i]);
    qf[i] = (float)q[i]; csf[i] = (float)cs[i]; csf[N + i] = (float)cs[N + i];
  }
  ad[0] = q; ad[1] = cs; rd[0] = Md; af[0] = qf; af[1] = csf; rf[0] = Mf;
  ROBOT_mass(ad, rd, iw, wd, 0);
  ROBOT_float_mass(af, rf, iw, wf, 0);
  for (i = 0; i < N * N; ++i) {
    double d = fabs(Md[i] - (double)Mf[i]);
    if (d > worst) worst = d;
    if (fabs(Md[i]) > scale) scale = fabs(Md[i]);
  }
  printf("%g %g\n", worst, scale);
  return worst <= 1e-5 * scale ? 0 : 1;
}
"""


@pytest.mark.parametrize("name", SHIPPED)
def test_double_and_float_kernels_in_one_image_and_one_file(name, tmp_path):
    """Both headers in one translation unit (each spells its own real type), both
    builds linked into one program (the float build's symbols are <robot>_float_*),
    and the two agree on M(q) to float precision."""
    pkg = ROOT / "generated" / name
    man = json.loads((pkg / "manifest.json").read_text())
    n = man["n"]
    mass = next(k for k in man["kernels"] if k["name"] == f"{name}_mass")
    src = (MIXED.replace("ROBOT", name).replace("N * N", f"{n * n}")
           .replace("2 * N", f"{2 * n}").replace("[N]", f"[{n}]").replace("i < N;", f"i < {n};")
           .replace("cs[N + i]", f"cs[{n} + i]").replace("csf[N + i]", f"csf[{n} + i]")
           .replace("SZW", str(max(1, mass["work"]["w"]))).replace("SZ", str(
               max(2, mass["work"]["arg"], mass["work"]["res"], mass["work"]["iw"]))))
    main = tmp_path / "mixed.c"
    main.write_text(src)
    exe = tmp_path / "mixed"
    res = subprocess.run(["cc", *STRICT, "-Wno-unused", "-I", str(pkg), "-o", str(exe),
                          str(main), str(pkg / "kernels.c"), str(pkg / "kernels_float.c"), "-lm"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout


def test_headers_document_every_kernel_and_argument():
    text = (ROOT / "generated" / "planar3" / "kernels_float.h").read_text()
    man = json.loads((ROOT / "generated" / "planar3" / "manifest.json").read_text())
    assert text.count("#ifndef PLANAR3_KERNELS_FLOAT_H") == 1
    assert not re.search(r"\bcasadi_(real|int)\b", text)  # the type is spelled out
    for k in man["kernels"]:
        block = text.split(f"/* {k['float_name']}:", 1)[1].split("*/", 1)[0]
        for i, arg in enumerate(k["inputs"]):
            assert f"arg[{i}] {arg['name']} ({arg['shape'][0]})" in block, (k["name"], arg)
    assert "[cos q; sin q]" in text


def test_package_readme_is_generated_from_its_manifest():
    pkg = ROOT / "generated" / "puma560"
    text = (pkg / "README.md").read_text()
    man = json.loads((pkg / "manifest.json").read_text())
    for k in man["kernels"]:
        assert f"`{k['name']}`" in text
    for f in man["controller"]["config_fields"]:
        assert f"`{f['name']}`" in text
    for p in man["a_d"]:
        assert f"| {p['name']} | {p['kind']} |" in text
    assert "../" not in text


def test_package_carries_its_spec_and_verify_needs_no_spec(tmp_path):
    pkg = _copy("planar3", tmp_path)
    man = json.loads((pkg / "manifest.json").read_text())
    import hashlib

    assert hashlib.sha256((pkg / "spec.yaml").read_bytes()).hexdigest() == man["spec_sha256"]
    proc = subprocess.run([*CODEGEN, "verify", str(pkg), "--samples", "4"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "within bounds" in proc.stderr


def test_verify_never_advises_overwriting_a_package_with_another_spec(tmp_path):
    """A user's own puma560.yaml with another mass: the shipped spec must not be picked,
    and the advice must not be `codegen <spec> --out <their package>`."""
    pkg = _copy("planar3", tmp_path)
    other = tmp_path / "planar3.yaml"
    other.write_text((ROOT / "robots" / "planar3.yaml").read_text().replace(
        "mass: 0.15", "mass: 0.25", 1))
    proc = subprocess.run([*CODEGEN, "verify", str(pkg), "--spec", str(other), "--samples",
                           "4"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert f"--out {pkg}" not in proc.stderr and "another folder" in proc.stderr, proc.stderr
