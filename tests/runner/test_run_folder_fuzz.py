"""Hostile run folders: a real run's log.npz and summary.json edited (an array missing,
non-finite, of another shape or type; the summary mutated, truncated or another arm's),
then read by every command that reads run folders: identify, calibrate and compare.
Each gives a RunnerError (compare: exit 2) with a message, or a finite result; never a
traceback."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT
from fuzz_yaml import FUZZ, mutated, values
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_runner.cli import main
from hil_runner.identify import identify, load_samples
from hil_runner.identify.calibrate import calibrate, load_poses
from hil_runner.package import RunnerError, load_package

PKG = load_package(ROOT / "generated" / "planar3")
# each example copies a folder and fits or compares it: a few dozen in make test
FOLDERS = settings(FUZZ, max_examples=max(20, FUZZ.max_examples // 20))


def _sil(out, robot: str, scenario: str, extra: str = "") -> None:
    sc = out.parent / f"{out.name}.yaml"
    sc.write_text((ROOT / "scenarios" / f"{scenario}.yaml").read_text() + extra)
    res = CliRunner().invoke(main, ["sil", "--robot", str(ROOT / "generated" / robot),
                                    "--scenario", str(sc), "--duration", "1.0", "-q",
                                    "--figures", "none", "--out", str(out)])
    assert res.exit_code == 0, res.output


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three untouched runs: planar3's (truth and sensed) and another arm's."""
    base = tmp_path_factory.mktemp("runs")
    _sil(base / "plain", "planar3", "planar3-excite")
    _sil(base / "sensed", "planar3", "planar3-excite",
         "plant:\n  noise: {q: 1e-4, tau: 0.01}\n  encoder_counts: 65536\n")
    _sil(base / "other", "scara4", "scara4-circle")
    return base


def test_the_untouched_runs_are_read_and_fitted(runs):
    """The fuzz below edits folders that identify, calibrate and compare all take."""
    for name in ("plain", "sensed"):
        s = load_samples([runs / name], PKG, cutoff=20.0, decimate=2)
        assert np.all(np.isfinite(identify(PKG, s, "wls").values))
        q, x = load_poses([runs / name], PKG)
        assert np.all(np.isfinite(calibrate(PKG, q, x).values))


arrays_edit = st.one_of(
    st.just(np.zeros((0, 3))), st.just(np.zeros((0,))), st.just(np.float64(1.0)),
    st.just(np.ones((7, 3))), st.just(np.ones((81, 2))), st.just(np.ones((81, 3, 2))),
    st.just(np.array(["a", "b"])), st.just(np.zeros((81, 3), complex)),
    st.just(np.zeros((81, 3), bool)),
    st.floats(allow_nan=True, allow_infinity=True).map(lambda v: np.full((81, 3), v)))


@st.composite
def edit(draw, folder_names=("plain", "sensed")):
    """(which run, what to do to it): applied by ``_apply`` to a copy."""
    name = draw(st.sampled_from(folder_names))
    how = draw(st.sampled_from(["array", "array", "drop", "rows", "transpose", "summary",
                                "field", "field", "foreign", "bytes", "truncate"]))
    return name, how, draw(st.data())


# what compare's tables, figures and claims, identify and calibrate read of a summary
READ = ["controller", "mode", "precision", "robot", "scenario", "ts", "task", "joint_types",
        "per_second", "windows", "average", "faults", "diverged", "interrupted", "truth",
        "final_position_error", "mean_position_error", "rms_position_error_window",
        "max_torque", "torque_limits", "trajectory_axes", "label", "spec_sha256", "sensors",
        "duration", "simulated", "real_time_factor", "wall_time"]


def _apply(src, dst, how, data) -> None:
    shutil.copytree(src, dst)
    log = dict(np.load(dst / "log.npz"))
    summary_text = (dst / "summary.json").read_text()
    key = data.draw(st.sampled_from(sorted(log)))
    if how == "array":
        value = data.draw(arrays_edit)
        if value.ndim and len(value) and data.draw(st.booleans()):
            # the run's own row count: only the columns or the values are wrong
            value = np.resize(value, (len(log[key]),) + value.shape[1:])
        log[key] = value
    elif how == "drop":
        del log[key]
    elif how == "rows":
        log[key] = log[key][:data.draw(st.integers(0, max(0, len(log[key]) - 1)))]
    elif how == "transpose":
        log[key] = np.asarray(log[key]).T.copy()
    elif how == "summary":
        (dst / "summary.json").write_text(data.draw(mutated(summary_text)))
        return
    elif how == "field":  # a value the readers read, at any depth below it
        summary = json.loads(summary_text)
        node, path = summary, [data.draw(st.sampled_from(READ))]
        while isinstance(node.get(path[-1]) if isinstance(node, dict) else None,
                         (dict, list)) and data.draw(st.booleans()):
            child = node[path[-1]]
            keys = list(child) if isinstance(child, dict) else list(range(len(child)))
            if not keys:
                break
            node = child
            path.append(data.draw(st.sampled_from(keys)))
        if isinstance(node, dict) and data.draw(st.integers(0, 4)) == 0:
            node.pop(path[-1], None)
        elif isinstance(node, (dict, list)):
            node[path[-1]] = data.draw(values)
        (dst / "summary.json").write_text(json.dumps(summary))
        return
    elif how == "foreign":
        shutil.copy(src.parent / "other" / "summary.json", dst / "summary.json")
        return
    elif how == "bytes":
        which = data.draw(st.sampled_from(["log.npz", "summary.json"]))
        (dst / which).write_bytes(data.draw(st.binary(max_size=300)))
        return
    else:
        raw = (dst / "log.npz").read_bytes()
        (dst / "log.npz").write_bytes(raw[:data.draw(st.integers(0, len(raw) - 1))])
        return
    np.savez(dst / "log.npz", **log)


@FOLDERS
@given(change=edit())
def test_an_edited_run_folder_is_refused_or_read(runs, change, tmp_path_factory):
    name, how, data = change
    run = tmp_path_factory.mktemp("edited") / name
    _apply(runs / name, run, how, data)
    try:
        s = load_samples([run], PKG, cutoff=20.0, decimate=2)
        values = identify(PKG, s, "wls").values
        assert values.shape == (len(PKG.a_d_names),) and np.all(np.isfinite(values))
    except RunnerError as exc:
        assert str(exc)
    try:
        q, x = load_poses([run], PKG)
        found = calibrate(PKG, q, x).values
        assert np.all(np.isfinite(found))
    except RunnerError as exc:
        assert str(exc)
    out = run.parent / "compare"
    res = CliRunner().invoke(main, ["compare", str(runs / "plain"), str(run),
                                    "--out", str(out)])
    assert res.exit_code in (0, 2) and "Traceback" not in res.output, (res.output, res.exception)
    if res.exit_code == 2:
        assert "hil-run" in res.output or "Error" in res.output


def test_another_arms_summary_over_a_planar3_log_is_refused(runs, tmp_path):
    """A folder whose summary is another arm's over planar3's log: four joints said, three
    logged. Every reader refuses it naming the array (it was read as planar3's until the
    robot check, and compare drew scara4's tables from planar3's arrays)."""
    run = tmp_path / "mixed"
    shutil.copytree(runs / "plain", run)
    shutil.copy(runs / "other" / "summary.json", run / "summary.json")
    for read in (lambda: load_samples([run], PKG), lambda: load_poses([run], PKG)):
        with pytest.raises(RunnerError, match=r"log.npz: damaged \(q has shape \(\d+, 3\), "
                                              "not rows of 4 columns"):
            read()
    res = CliRunner().invoke(main, ["compare", str(run), "--out", str(tmp_path / "c")])
    assert res.exit_code == 2 and "not rows of 4 columns" in res.output, res.output
