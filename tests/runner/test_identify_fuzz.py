"""Hostile input at the new boundaries: the identification and calibration CSVs, the
identified/calibrated YAML a scenario reads, codegen fmu's JSON config, and the model
API's arguments. Each gives a RunnerError (or, for the model API, a ValueError) with a
message, or a result; never another exception."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT
from fuzz_yaml import FUZZ, mutated
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_runner.identify import identify, load_samples
from hil_runner.identify.calibrate import calibrate, load_poses
from hil_runner.model import load_model
from hil_runner.package import RunnerError, load_package
from hil_runner.scenario.estimates_file import read_identified

PLANAR3 = ROOT / "generated" / "planar3"
PKG = load_package(PLANAR3)
# float(): numpy 2 prints a numpy scalar's repr as np.float64(...), which made every
# row of this "good" file unreadable, so the fuzz below never reached a fit
GOOD_CSV = "t,q1,q2,q3,tau1,tau2,tau3\n" + "\n".join(
    f"{k * 0.01!r},{float(np.sin(k * 0.1))!r},{float(np.cos(k * 0.07))!r},"
    f"{float(np.sin(k * 0.05))!r},{float(np.cos(k * 0.1))!r},0.1,0.2"
    for k in range(120)) + "\n"
cells = st.one_of(st.just(""), st.just("nan"), st.just("inf"), st.just("-1e400"),
                  st.just("1e308"), st.text(max_size=6), st.floats().map(repr))


@st.composite
def hostile_csv(draw) -> str:
    lines = GOOD_CSV.splitlines()
    how = draw(st.sampled_from(["cell", "row", "header", "bytes", "truncate"]))
    if how == "cell":
        for _ in range(draw(st.integers(1, 5))):
            i = draw(st.integers(0, len(lines) - 1))
            row = lines[i].split(",")
            row[draw(st.integers(0, len(row) - 1))] = draw(cells)
            lines[i] = ",".join(row)
    elif how == "row":
        lines.insert(draw(st.integers(0, len(lines))), draw(st.text(max_size=40)))
    elif how == "header":
        lines[0] = ",".join(draw(st.permutations(lines[0].split(",")))[:draw(
            st.integers(0, 7))])
    elif how == "bytes":
        return draw(st.text(max_size=300))
    else:
        lines = lines[:draw(st.integers(0, 12))]
    return "\n".join(lines) + "\n"


def test_the_good_csv_is_read(tmp_path):
    """The fuzz below mutates a file that is read and fitted whole."""
    path = tmp_path / "log.csv"
    path.write_text(GOOD_CSV)
    s = load_samples([path], PKG, cutoff=5.0)
    assert s.count > 0 and np.all(np.isfinite(identify(PKG, s, "wls").values))


# each example filters, builds the regressor and solves: fewer of them (make fuzz runs
# more: FUZZ_EXAMPLES)
HEAVY = settings(FUZZ, max_examples=max(40, FUZZ.max_examples // 25))
MEDIUM = settings(FUZZ, max_examples=max(100, FUZZ.max_examples // 3))


@HEAVY
@given(text=hostile_csv())
def test_hostile_identification_csv(text, tmp_path_factory):
    path = tmp_path_factory.mktemp("csv") / "log.csv"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    try:
        s = load_samples([path], PKG, cutoff=5.0)
        identify(PKG, s, "wls")
    except RunnerError as exc:
        assert str(exc)


@HEAVY
@given(text=hostile_csv())
def test_hostile_calibration_csv(text, tmp_path_factory):
    path = tmp_path_factory.mktemp("csv") / "tracker.csv"
    path.write_bytes(text.replace("tau1", "x").replace("tau2", "y").replace(
        "tau3", "phi").encode("utf-8", "surrogatepass"))
    try:
        calibrate(PKG, *load_poses([path], PKG))
    except RunnerError as exc:
        assert str(exc)


IDENTIFIED = ("robot: planar3\nspec_sha256: " + PKG.manifest["spec_sha256"] + "\na_d:\n"
              + "".join(f"  {e['name']}: {{value: {e['value']!r}, std: 0.1}}\n"
                        for e in PKG.manifest["a_d"]))


@MEDIUM
@given(data=st.data())
def test_hostile_identified_yaml(data, tmp_path_factory):
    path = tmp_path_factory.mktemp("y") / "id.yaml"
    path.write_bytes(data.draw(mutated(IDENTIFIED)).encode("utf-8", "surrogatepass"))
    try:
        values = read_identified(path, PKG)
    except RunnerError as exc:
        assert str(exc)
        return
    assert values.shape == (len(PKG.a_d_names),) and np.all(np.isfinite(values))


@MEDIUM
@given(doc=st.recursive(st.one_of(st.none(), st.booleans(), st.integers(), st.floats(),
                                  st.text(max_size=5)),
                        lambda kids: st.one_of(st.lists(kids, max_size=4),
                                               st.dictionaries(st.sampled_from(
                                                   ["K", "alpha", "ts", "kind", "W", "x",
                                                    "config", "robot"]), kids, max_size=4)),
                        max_leaves=12))
def test_hostile_fmu_config(doc, tmp_path_factory):
    from generator.fmu.build import FmuError, read_config

    path = tmp_path_factory.mktemp("c") / "cfg.json"
    path.write_text(json.dumps(doc))
    try:
        read_config(path, PKG.manifest)
    except FmuError as exc:
        assert str(exc)


MODEL = load_model(PLANAR3)
values = st.one_of(st.none(), st.text(max_size=3), st.integers(-3, 3), st.floats(),
                   st.lists(st.floats(), max_size=5),
                   st.lists(st.lists(st.floats(), min_size=3, max_size=3), max_size=3),
                   st.just(np.zeros((2, 3, 3))), st.just(np.zeros(3, complex)),
                   st.just(np.array(["a", "b", "c"])))


@FUZZ
@given(args=st.lists(values, min_size=0, max_size=4))
def test_hostile_model_arguments(args):
    for method in (MODEL.mass, MODEL.coriolis, MODEL.forward_dynamics):
        try:
            out = method(*args)
        except (ValueError, TypeError) as exc:  # ShapeError is a ValueError
            assert str(exc)
            continue
        assert isinstance(out, np.ndarray)


GOOD = {"t": np.arange(120) * 0.01,
        "q": np.column_stack([np.sin(np.arange(120) * c) for c in (0.1, 0.07, 0.05)]),
        "tau": np.column_stack([np.cos(np.arange(120) * 0.1), np.full(120, 0.1),
                                np.full(120, 0.2)])}
mat_values = st.one_of(
    st.just(np.zeros((0, 3))), st.just(np.full((120, 3), np.nan)), st.just(np.ones((5, 2))),
    st.just(np.ones((120, 4))), st.just(np.ones(120)), st.just("text"),
    st.just(np.array([1, 2], dtype=object)), st.just({"data": np.ones((120, 3))}),
    st.just({"nodata": 1.0}), st.just(np.arange(120.0)[::-1]),
    st.floats(allow_nan=True).map(lambda x: np.full((120, 3), x)))


@HEAVY
@given(data=st.data())
def test_hostile_identification_mat(data, tmp_path_factory):
    """A .mat file with a variable missing, of another shape or type, non-finite, or
    bytes that are no .mat at all: a RunnerError with a message, or a result."""
    from scipy.io import savemat

    path = tmp_path_factory.mktemp("mat") / "log.mat"
    how = data.draw(st.sampled_from(["value", "drop", "bytes"]))
    if how == "bytes":
        path.write_bytes(data.draw(st.binary(max_size=400)))
    else:
        doc = dict(GOOD)
        key = data.draw(st.sampled_from(sorted(doc)))
        if how == "drop":
            del doc[key]
        else:
            doc[key] = data.draw(mat_values)
        try:
            savemat(path, doc)
        except (ValueError, TypeError):
            return  # savemat itself would not write it
    try:
        identify(PKG, load_samples([path], PKG, cutoff=5.0), "wls")
    except RunnerError as exc:
        assert str(exc)


def test_a_mat_file_identifies_as_its_csv_does(tmp_path):
    """The same samples as a CSV and as a .mat (plain variables, or log.mat's structs
    with q.time): the same parameters to the last bit."""
    from scipy.io import savemat

    m = load_model(PLANAR3)
    t = np.arange(0.0, 4.0, 0.002)
    q = np.column_stack([0.8 * np.sin(2 * np.pi * f * t + p)
                         for f, p in ((0.25, 0.0), (0.5, 1.0), (0.75, 2.0))])
    qd = np.gradient(q, t, axis=0)
    tau = m.inverse_dynamics(q, qd, np.gradient(qd, t, axis=0))
    csv_path = tmp_path / "log.csv"
    head = ["t", "q1", "q2", "q3", "tau1", "tau2", "tau3"]
    np.savetxt(csv_path, np.column_stack([t, q, tau]), delimiter=",",
               header=",".join(head), comments="", fmt="%.17g")
    savemat(tmp_path / "plain.mat", {"t": t, "q": q, "tau": tau})
    savemat(tmp_path / "structs.mat", {"q": {"time": t[:, None], "data": q},
                                       "tau": {"time": t[:, None], "data": tau.T}})
    want = identify(PKG, load_samples([csv_path], PKG), "wls").values
    for name in ("plain.mat", "structs.mat"):
        got = identify(PKG, load_samples([tmp_path / name], PKG), "wls").values
        np.testing.assert_array_equal(got, want)


def _sil(tmp_path, robot: str, scenario: str, extra: str = ""):
    from click.testing import CliRunner

    from hil_runner.cli import main

    sc = tmp_path / f"{robot}.yaml"
    sc.write_text((ROOT / "scenarios" / f"{scenario}.yaml").read_text() + extra)
    out = tmp_path / f"run-{robot}"
    res = CliRunner().invoke(main, ["sil", "--robot", str(ROOT / "generated" / robot),
                                    "--scenario", str(sc), "--duration", "0.5", "-q",
                                    "--figures", "none", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_a_run_of_another_arm_or_spec_is_refused_with_sensors_too(tmp_path):
    """The robot and spec checks ran only for runs without sensor models: another arm's
    noisy run was fitted, exit 0. Both now run first, and a run's summary names its
    spec (it did not, so the spec check could never run)."""
    noisy = "plant:\n  noise: {q: 1e-4, tau: 0.01}\n  encoder_counts: 65536\n"
    run = _sil(tmp_path, "scara4", "scara4-circle", noisy)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["spec_sha256"] == load_package(ROOT / "generated" / "scara4") \
        .manifest["spec_sha256"]
    with pytest.raises(RunnerError, match="is a run of 'scara4', not of 'planar3'"):
        load_samples([run], PKG)
    mine = _sil(tmp_path, "planar3", "planar3-excite", noisy)
    summary = json.loads((mine / "summary.json").read_text())
    summary["spec_sha256"] = "0" * 64
    (mine / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(RunnerError, match="was run with another spec of planar3"):
        load_samples([mine], PKG)


def test_a_log_without_its_arrays_or_a_torque_of_zeros_is_refused(tmp_path):
    run = _sil(tmp_path, "planar3", "planar3-excite")
    arrays = dict(np.load(run / "log.npz"))
    for gone in ("q", "q_dot", "tau"):
        np.savez(run / "log.npz", **{k: v for k, v in arrays.items() if k != gone})
        with pytest.raises(RunnerError, match=f"lacks {gone}|fields {gone} missing"):
            load_samples([run], PKG)
    zeros = tmp_path / "zeros.csv"
    zeros.write_text(GOOD_CSV.splitlines()[0] + "\n" + "\n".join(
        f"{k * 0.01!r},{float(np.sin(k * 0.1))!r},{float(np.cos(k * 0.07))!r},"
        f"{float(np.sin(k * 0.05))!r},0,0,0" for k in range(300)) + "\n")
    with pytest.raises(RunnerError, match="the torque is zero in every sample"):
        identify(PKG, load_samples([zeros], PKG))


def test_calibration_reads_what_a_runs_encoders_read(tmp_path):
    """calibrate on a run with sensor models read the simulated truth, unlike identify:
    it now takes q_sensed (a 2^10-count encoder's grid here) as identify does."""
    from hil_runner.identify.calibrate import load_poses

    run = _sil(tmp_path, "planar3", "planar3-excite", "plant:\n  encoder_counts: 1024\n")
    arrays = np.load(run / "log.npz")
    q, _ = load_poses([run], PKG)
    assert np.array_equal(q, arrays["q_sensed"]) and not np.array_equal(q, arrays["q"])
    step = 2 * np.pi / 1024  # every reading on the encoder's grid
    assert np.allclose(np.round(q / step) * step, q, rtol=0, atol=1e-9)


def test_a_runs_own_log_mat_identifies_as_its_folder_does(tmp_path):
    """A run's log.mat was read without the zero-order-hold correction its folder gets
    (the issue's p4 4 % low, 6.8 deviations off): the same parameters from either."""
    pytest.importorskip("scipy")
    run = _sil(tmp_path, "planar3", "planar3-excite")
    if not (run / "log.mat").is_file():
        pytest.skip("no log.mat written (scipy)")
    from_folder = identify(PKG, load_samples([run], PKG), "wls").values
    mat = tmp_path / "log.mat"
    mat.write_bytes((run / "log.mat").read_bytes())
    from_mat = identify(PKG, load_samples([mat], PKG), "wls").values
    np.testing.assert_allclose(from_mat, from_folder, rtol=1e-9, atol=1e-12)
