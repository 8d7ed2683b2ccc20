"""``codegen verify``: passes on a true package, fails on a wrong one, refuses a stale one."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

from conftest import ROOT

CODEGEN = [sys.executable, "-c", "from generator.cli import entry; entry()"]


def _verify(*args: str):
    return subprocess.run([*CODEGEN, "verify", *args], capture_output=True, text=True,
                          cwd=ROOT)


def test_verify_passes_on_a_shipped_package():
    res = _verify("generated/planar3", "--samples", "16")
    assert res.returncode == 0, res.stderr
    rows = [ln for ln in res.stdout.splitlines() if ln.startswith("| planar3_")]
    assert len(rows) == 16 and all(ln.endswith("| yes |") for ln in rows)
    # the identifiability row: the 9 base parameters, full rank, well conditioned
    ident = [ln for ln in res.stdout.splitlines() if "Y_d identifiable" in ln]
    assert len(ident) == 1 and "rank 9 of 9" in ident[0] and ident[0].endswith("| yes |")


def test_verify_catches_a_wrong_constant_in_the_c(tmp_path):
    pkg = tmp_path / "planar3"
    shutil.copytree(ROOT / "generated" / "planar3", pkg)
    src = (pkg / "kernels.c").read_text()
    # change one literal of the mass kernel's body: the kind of drift a hand edit causes
    body_start = src.index("/* planar3_mass:")
    m = re.search(r"(\d+\.\d+e[+-]\d+)", src[body_start:])
    assert m
    at = body_start + m.start()
    wrong = src[:at] + "7.7e-01" + src[at + len(m.group(1)):]
    (pkg / "kernels.c").write_text(wrong)
    res = _verify(str(pkg), "--spec", "robots/planar3.yaml", "--samples", "8")
    assert res.returncode == 1, res.stdout + res.stderr
    assert "MISMATCH" in res.stderr and "planar3_mass" in res.stderr
    assert "| planar3_mass |" in res.stdout and "**NO**" in res.stdout


def test_verify_refuses_a_package_from_another_spec(tmp_path):
    spec = tmp_path / "planar3.yaml"
    spec.write_text((ROOT / "robots/planar3.yaml").read_text().replace("mass: 0.15",
                                                                       "mass: 0.16"))
    res = _verify("generated/planar3", "--spec", str(spec))
    assert res.returncode == 2 and "is not the spec" in res.stderr
    # the advice never points codegen at the package itself (it may be a user's arm)
    assert "--out generated/planar3" not in res.stderr and "another folder" in res.stderr


def test_verify_on_a_non_package_is_a_clear_error(tmp_path):
    res = _verify(str(tmp_path))
    assert res.returncode == 2 and "not a generated package" in res.stderr
    assert "Traceback" not in res.stderr


def test_verify_checks_the_grouping_against_the_spec_itself(tmp_path):
    """The last row compares Y_d a_d with a recursion on the spec's own standard
    parameters, so a base-parameter value off by 1e-9 (a rounded grouping coefficient)
    is a mismatch, although every kernel still equals the model it was made from."""
    pkg = tmp_path / "planar3"
    shutil.copytree(ROOT / "generated" / "planar3", pkg)
    good = _verify(str(pkg), "--samples", "4")
    assert good.returncode == 0 and "vs the spec's own recursion" in good.stdout
    man = json.loads((pkg / "manifest.json").read_text())
    man["a_d"][0]["value"] *= 1 + 1e-9
    (pkg / "manifest.json").write_text(json.dumps(man))
    bad = _verify(str(pkg), "--samples", "4")
    assert bad.returncode == 1, bad.stdout + bad.stderr
    row = next(ln for ln in bad.stdout.splitlines() if "spec's own recursion" in ln)
    assert row.rstrip().endswith("**NO** |"), row


def test_verify_passes_on_a_pose_task_package_past_90_degrees(tmp_path_factory):
    """A pose-task package (the UR5 from its URDF): its task_error kernel is judged on
    rotation vectors up to |r| = 3.5 rad, most of them past 90 degrees of error, where
    SymEngine's CSE mis-evaluated the textbook d/dt log(R R_d^T) (off by up to 800) and
    verify called the correct C a MISMATCH. The reference now agrees to rounding."""
    from conftest import ur5_pose_package

    package = ur5_pose_package(tmp_path_factory)
    res = _verify(str(package), "--samples", "64")
    assert res.returncode == 0, res.stdout + res.stderr
    row = next(ln for ln in res.stdout.splitlines() if ln.startswith("| ur5_task_error"))
    symbolic = float(row.split("|")[4])
    assert row.endswith("| yes |") and symbolic < 1e-12, row


def test_the_verify_samples_reach_past_90_degrees_of_orientation_error():
    """The state sampler itself (so that the test above exercises the branch)."""
    import casadi as ca
    import numpy as np

    from generator.numeric.kernels import _task_error_kernel
    from generator.numeric.rotation import rotation_matrix
    from generator.verify.check import sample_inputs

    k = _task_error_kernel(6)
    rng = np.random.default_rng(0)
    r, rd = ca.SX.sym("r", 3), ca.SX.sym("rd", 3)
    E = ca.Function("E", [r, rd], [ca.mtimes(rotation_matrix(r), rotation_matrix(rd).T)])
    angles = []
    for _ in range(8):  # the first eight: the ones the symbolic column is judged on
        x, _, xd, _ = sample_inputs(k, rng)
        m = np.array(E(x[3:], xd[3:]))
        angles.append(np.degrees(np.arccos(np.clip((np.trace(m) - 1) / 2, -1, 1))))
    assert sum(a > 90 for a in angles) >= 3, angles
