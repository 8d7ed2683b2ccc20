"""hil-run sil / compare from the command line: outputs, refusals, bad input."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT

from hil_runner.cli import main

PKG = str(ROOT / "generated" / "planar3")
PAPER = str(ROOT / "scenarios" / "paper.yaml")
LITERAL = str(ROOT / "scenarios" / "paper-literal.yaml")


def sil(*args: str):
    return CliRunner().invoke(main, ["sil", "--robot", PKG, "-q", *args])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    out = {}
    for name, extra in (("rv", ["--controller", "rv"]), ("rvs", ["--controller", "rvs"]),
                        ("lit", ["--controller", "rv", "--scenario", LITERAL])):
        res = sil(*extra, "--out", str(base / name))
        assert res.exit_code == 0, res.output
        out[name] = base / name
    return out


def test_sil_writes_the_run_folder(runs):
    d = runs["rv"]
    for f in ("summary.json", "log.npz", "tables.md", "fig4_tracking.png",
              "fig5_task_errors.png", "fig6_torques.png", "fig7_estimates.png"):
        assert (d / f).is_file(), f
    s = json.loads((d / "summary.json").read_text())
    for key in ("controller", "mode", "robot", "scenario", "ts", "duration", "per_second",
                "average", "rms_position_error_5_10", "final_position_error", "faults",
                "diverged"):
        assert key in s
    assert s["controller"] == "rv" and s["mode"] == "sil" and s["robot"] == "planar3"
    assert [p["t"] for p in s["per_second"]] == list(range(1, 11))
    # per-second samples are the log's values at t = 1..10 s
    with np.load(d / "log.npz") as log:
        k = int(round(3.0 / s["ts"]))
        np.testing.assert_allclose(s["per_second"][2]["task_error"],
                                   np.abs(log["x"][k] - log["x_d"][k]))
        np.testing.assert_allclose(s["per_second"][2]["torque"], np.abs(log["tau"][k]))
    assert np.isclose(s["average"]["position_error"],
                      np.mean([p["position_error"] for p in s["per_second"]]))
    assert s["final_position_error"] < 1e-3 and not s["diverged"]["diverged"]
    tables = (d / "tables.md").read_text()
    assert "the paper's RV (printed)" in tables and "ours: RV paper" in tables


def test_paper_literal_is_reported_diverged_cleanly(runs):
    d = runs["lit"]
    s = json.loads((d / "summary.json").read_text())  # strict JSON: no NaN anywhere
    assert s["diverged"]["diverged"] and 0 < s["diverged"]["time"] < 10
    with np.load(d / "log.npz") as log:
        for k in log.files:
            assert np.all(np.isfinite(log[k])), k
    assert "diverged" in (d / "tables.md").read_text()


def test_compare_reports_the_claims(runs, tmp_path):
    res = CliRunner().invoke(main, ["compare", str(runs["rv"]), str(runs["rvs"]),
                                    str(runs["lit"]), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    claims = {c["claim"]: c["holds"] for c in data["claims"]}
    assert claims["RV converges on the paper scenario"] is True
    assert claims["RV tracks better than RVS (lower mean error, Tables 1 and 3)"] is True
    assert claims["The gains as printed (K = 30) work at Ts = 5 ms"] is False
    assert (tmp_path / "cmp" / "claims.md").is_file()


def test_existing_run_is_not_replaced_without_force(runs):
    before = (runs["rv"] / "summary.json").read_bytes()
    res = sil("--out", str(runs["rv"]))
    assert res.exit_code == 2 and "--force" in res.output
    assert (runs["rv"] / "summary.json").read_bytes() == before


def test_folder_not_made_by_us_is_refused_even_with_force(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    res = sil("--out", str(mine), "--force", "--duration", "0.1")
    assert res.exit_code == 2 and "not written by hil-run" in res.output
    assert (mine / "notes.txt").read_text() == "keep me"


def test_python_plant_path_runs(tmp_path):
    res = sil("--plant", "python", "--duration", "0.5", "--out", str(tmp_path / "py"))
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "py" / "summary.json").read_text())["plant"] == "python"


def test_missing_package_is_a_clear_error(tmp_path):
    res = CliRunner().invoke(main, ["sil", "--robot", str(tmp_path / "nope"), "-q"])
    assert res.exit_code == 2 and "codegen" in res.output


BAD = [
    ("ts: -1\n", "ts: must be >= 1e-05, got -1"),
    ("gains:\n  rv: {alpha: 10, gamma: 3}\n", "gains.rv.gamma: unknown key 'gamma'"),
    ("gains:\n  Gamma_d: {inertia: 1.0e-4}\n", "no value for p7"),
    ("gains:\n  K: [[1, 2], [3, 4]]\n", "expected a 3x3 gain"),
    ("gains:\n  K: [[1, 2, 0], [3, 4, 0], [0, 0, 1]]\n", "gains.K: must be symmetric"),
    ("trajectory:\n  center: [0.5, 0.5]\n  radius: 0.01\n", "out of reach"),
    ("safety:\n  safe_mode: panic\n", "safety.safe_mode: got 'panic' (allowed: zero, gravity)"),
    ("trajectory:\n  hold: {theta: 1}\n", "trajectory.hold.theta: unknown key 'theta'"),
    ("plant:\n  payload: -0.2\n", "plant.payload: must be >= 0, got -0.2"),
    ("colour: red\n", "unknown key"),
]


@pytest.mark.parametrize("patch,message", BAD)
def test_bad_scenario_exits_2_with_a_located_message(tmp_path, patch, message):
    import yaml

    base = yaml.safe_load(open(PAPER))
    base.update(yaml.safe_load(patch) if "trajectory" not in patch and "gains" not in patch
                else {})
    for key in ("trajectory", "gains"):
        if patch.startswith(key):
            merged = dict(base[key])
            merged.update(yaml.safe_load(patch)[key])
            base[key] = merged
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(base))
    out = tmp_path / "out"
    res = sil("--scenario", str(path), "--out", str(out))
    assert res.exit_code == 2, res.output
    assert message in res.output and f"{path}:" in res.output, res.output
    assert "Traceback" not in res.output
    assert not out.exists()


def test_sil_help_names_every_option():
    res = CliRunner().invoke(main, ["sil", "--help"])
    for opt in ("--robot", "--controller", "--scenario", "--precision", "--duration",
                "--plant", "--out", "--force"):
        assert opt in res.output


def test_regenerated_package_in_another_place_runs(tmp_path):
    """The runner reads only the package folder: a copy elsewhere runs the same."""
    shutil.copytree(PKG, tmp_path / "pkg")
    res = CliRunner().invoke(main, ["sil", "--robot", str(tmp_path / "pkg"), "-q",
                                    "--duration", "0.2", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output


def test_run_writes_csv_and_mat_beside_the_npz(runs):
    """per_second.csv: absolute and signed errors and torques, with units; log.mat: a
    struct per signal with its time, data, units and name, x_dot_d beside x_d (their
    derivative, by finite differences of x_d), flags as integers."""
    import csv

    from scipy.io import loadmat

    d = runs["rv"]
    s = json.loads((d / "summary.json").read_text())
    with open(d / "per_second.csv") as f:
        rows = list(csv.reader(f))
    head = rows[0]
    assert head[:2] == ["t_s", "abs_err_x_m"] and len(rows) == 1 + len(s["per_second"])
    assert float(rows[3][4]) == pytest.approx(s["per_second"][2]["position_error"], rel=1e-8)
    signed = [head.index(c) for c in ("err_x_m", "err_y_m", "tau1_Nm", "tau2_Nm")]
    absolute = [head.index(c) for c in ("abs_err_x_m", "abs_err_y_m", "abs_tau1_Nm",
                                        "abs_tau2_Nm")]
    values = np.array([[float(r[i]) for i in signed] for r in rows[1:]])
    np.testing.assert_allclose(np.abs(values),
                               [[float(r[i]) for i in absolute] for r in rows[1:]], rtol=1e-8)
    assert (values < 0).any()  # signed: not the absolute values again
    mat = loadmat(d / "log.mat", simplify_cells=True)
    with np.load(d / "log.npz") as log:
        np.testing.assert_array_equal(mat["x"]["data"], log["x"])
        np.testing.assert_array_equal(mat["tau"]["data"], log["tau"])
        np.testing.assert_array_equal(mat["q"]["time"], log["t"])
        assert mat["flags"]["data"].dtype == np.uint16
        t, x_d = log["t"], log["x_d"]
    assert list(mat["x"]["units"]) == ["m", "m", "rad"]
    assert list(mat["tau"]["units"]) == ["N m"] * 3
    assert list(mat["x_dot_d"]["units"]) == ["m/s", "m/s", "rad/s"]
    fd = np.gradient(x_d, t, axis=0)
    assert np.max(np.abs(fd[5:-5] - mat["x_dot_d"]["data"][5:-5])) < 1e-3
    assert float(np.ravel(mat["ts"])[0]) == s["ts"]
    assert {"log.mat", "per_second.csv", "log.npz"} <= set(s["files"])


def test_one_mean_error_everywhere(runs, tmp_path):
    """The console, summary.json, tables and claims.md report the same mean (the
    per-second samples, the paper's Table 3); it used to be 0.1597 mm on the console and
    0.113 mm in the claims."""
    s = json.loads((runs["rv"] / "summary.json").read_text())
    mean = s["mean_position_error"]
    assert mean == pytest.approx(np.mean([p["position_error"] for p in s["per_second"]]))
    assert "sampled at t = 1, 2, ... s" in s["mean_position_error_definition"]
    line = sil("--out", str(tmp_path / "again")).output
    assert f"mean {mean * 1e3:.4f} mm (per-second samples)" in line, line
    res = CliRunner().invoke(main, ["compare", str(runs["rv"]), str(runs["rvs"]), "--out",
                                    str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    claims = (tmp_path / "cmp" / "claims.md").read_text()
    assert f"mean {mean * 1e3:.3f} mm (per-second samples)" in claims, claims


def test_the_scenario_help_names_every_shipped_scenario():
    import re

    from hil_runner.cli.common import SHIPPED
    from hil_runner.scenario import shipped_scenarios

    named = set(re.findall(r"[a-z0-9][a-z0-9-]*", SHIPPED))
    missing = sorted(set(shipped_scenarios()) - named)
    assert not missing, f"--scenario's help does not name {missing}"
