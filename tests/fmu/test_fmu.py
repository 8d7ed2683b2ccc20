"""codegen fmu: the package's plant and controller as FMI 2.0 co-simulation FMUs, checked
by FMPy (PyPI ``fmpy``, an FMI client nobody here wrote): its validator finds nothing,
and the two FMUs connected in a co-simulation loop driven through FMPy's FMI calls
reproduce the double SIL paper run (hil-run's C loop); the gains are tunable between
steps, a fixed parameter is not; bad requests get a clear error and exit 2."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT
from fuzz_yaml import FUZZ
from hypothesis import given, settings
from hypothesis import strategies as st

from generator.fmu.cli import fmu as fmu_cli
from hil_runner.api import simulate
from hil_runner.package import load_package
from hil_runner.scenario import load_scenario, resolve_scenario

fmpy = pytest.importorskip("fmpy", reason="fmpy is not installed (make venv installs it)")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

PLANAR3 = ROOT / "generated" / "planar3"


def _make(tmp_path, *args) -> tuple[int, str]:
    res = CliRunner().invoke(fmu_cli, [str(a) for a in args])
    return res.exit_code, res.output


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu")
    made = {}
    for part, precision in (("plant", "double"), ("controller", "double"),
                            ("controller", "float")):
        path = out / f"{part}_{precision}.fmu"
        code, text = _make(out, PLANAR3, "--part", part, "--precision", precision,
                           "--out", path)
        assert code == 0, text
        made[(part, precision)] = path
    return made


def test_fmpy_validates_every_fmu(fmus):
    for path in fmus.values():
        assert validate_fmu(str(path)) == [], path
        names = zipfile.ZipFile(path).namelist()
        md = read_model_description(str(path))
        ident = md.coSimulation.modelIdentifier
        assert f"binaries/linux64/{ident}.so" in names and f"sources/{ident}.c" in names
        # every source the description names is in the archive
        xml = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
        listed = {f"sources/{e.get('name')}" for e in xml.iter("File")}
        assert listed and listed <= set(names)


def test_the_description_has_units_and_tunable_gains(fmus):
    md = read_model_description(str(fmus[("controller", "double")]))
    by = {v.name: v for v in md.modelVariables}
    assert by["q[1]"].causality == "input" and by["q[1]"].unit == "rad"
    assert by["tau[3]"].causality == "output" and by["tau[3]"].unit == "N.m"
    assert by["x_dot_d[1]"].unit == "m/s" and by["x_ddot_d[3]"].unit == "rad/s2"  # phi
    assert by["K[2,3]"].variability == "fixed" and by["K[2,3]"].unit == "N.m.s/rad"
    assert by["alpha"].variability == "tunable" and by["alpha"].unit == "1/s"
    # the tunables are the scalars and the matrices' scales: a handful, not p^2 entries
    tunable = sorted(v.name for v in md.modelVariables if v.variability == "tunable")
    assert tunable == ["Gamma_d_scale", "Gamma_k_scale", "K_scale", "alpha", "beta"], tunable
    assert by["ts"].variability == "fixed" and by["ts"].unit == "s"
    assert by["kind"].type == "Integer" and by["flags"].causality == "output"
    plant = {v.name: v for v in read_model_description(str(fmus[("plant", "double")]))
             .modelVariables}
    assert plant["tau[1]"].causality == "input" and plant["x[1]"].unit == "m"
    assert plant["x[3]"].unit == "rad" and plant["q_dot0[2]"].variability == "fixed"


_UNZIPPED: dict = {}


def _unzipped(path) -> str:
    """An FMU's folder, unzipped once: instances of one FMU may share it (FMI 2.0)."""
    if str(path) not in _UNZIPPED:
        _UNZIPPED[str(path)] = extract(str(path))
    return _UNZIPPED[str(path)]


class Slave:
    """One FMU through FMPy's FMI 2.0 calls, its variables by name."""

    def __init__(self, path, name: str):
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.type = {v.name: v.type for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=_unzipped(path),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()

    def vec(self, name: str, size: int) -> list[int]:
        return [self.vr[f"{name}[{i + 1}]"] for i in range(size)]

    def set_config(self, config, fields) -> None:
        for f in fields:
            value = getattr(config, f["name"])
            if f["ctype"] != "real":
                self.fmu.setInteger([self.vr[f["name"]]], [int(value)])
                continue
            flat = np.asarray(value, dtype=float).ravel(order="F")
            if not f["array"]:
                self.fmu.setReal([self.vr[f["name"]]], [float(flat[0])])
                continue
            names = [v for v in self.vr if v.startswith(f"{f['name']}[")]
            order = sorted(names, key=lambda v: self.vr[v])  # column-major, as written
            self.fmu.setReal([self.vr[v] for v in order], list(flat))


def _cosimulate(fmus, precision: str, duration: float, tune=None):
    pkg = load_package(PLANAR3)
    sc = load_scenario(resolve_scenario("paper"), pkg)
    n, m = pkg.n, pkg.m
    plant = Slave(fmus[("plant", "double")], "plant")
    ctrl = Slave(fmus[("controller", precision)], "ctrl")
    plant.fmu.setReal(plant.vec("q0", n) + plant.vec("q_dot0", n),
                      list(sc.q0) + list(sc.q_dot0))
    plant.fmu.setReal([plant.vr["payload_delta"]], [sc.plant.payload_delta])
    ctrl.set_config(sc.configs["rv"], pkg.manifest["controller"]["config_fields"])
    plant.fmu.exitInitializationMode()
    ctrl.fmu.exitInitializationMode()
    outs = plant.vec("q", n) + plant.vec("q_dot", n) + plant.vec("x", m) + plant.vec("x_dot", m)
    ins = ctrl.vec("q", n) + ctrl.vec("q_dot", n) + ctrl.vec("x", m) + ctrl.vec("x_dot", m)
    ref = ctrl.vec("x_d", m) + ctrl.vec("x_dot_d", m) + ctrl.vec("x_ddot_d", m)
    tau_c, tau_p = ctrl.vec("tau", n), plant.vec("tau", n)
    limits = sc.plant.torque_limits
    steps = int(round(duration / sc.ts))
    log = {"q": [], "x": [], "tau": [], "flags": [], "a_d_hat": []}
    est = ctrl.vec("a_d_hat", len(pkg.a_d_names))
    for k in range(steps):
        t = k * sc.ts
        if tune is not None:
            tune(k, ctrl)
        y = plant.fmu.getReal(outs)
        x_d, x_dot_d, x_ddot_d = sc.trajectory(t)
        ctrl.fmu.setReal(ins + ref, list(y) + list(x_d) + list(x_dot_d) + list(x_ddot_d))
        ctrl.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=sc.ts)
        tau = np.array(ctrl.fmu.getReal(tau_c))
        if limits is not None:
            tau = np.clip(tau, -limits, limits)
        log["q"].append(y[:n])
        log["x"].append(y[2 * n:2 * n + m])
        log["tau"].append(tau)
        log["flags"].append(ctrl.fmu.getInteger([ctrl.vr["flags"]])[0])
        log["a_d_hat"].append(ctrl.fmu.getReal(est))
        plant.fmu.setReal(tau_p, list(tau))
        plant.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=sc.ts)
    for s in (plant, ctrl):
        s.fmu.terminate()
        s.fmu.freeInstance()
    return {k: np.array(v) for k, v in log.items()}


@pytest.mark.parametrize("precision", ["double", "float"])
def test_two_fmus_in_fmpy_reproduce_the_sil_run(fmus, tmp_path, precision):
    """The paper's RV run, 10 s: FMU plant and FMU controller against hil-run's C loop;
    1e-12 asked, and it comes out bit for bit (the same C, the same order)."""
    duration = 10.0
    sil = simulate(PLANAR3, "paper", "rv", precision=precision, duration=duration,
                   build_dir=tmp_path)
    co = _cosimulate(fmus, precision, duration)
    ref = sil.arrays
    for key in ("q", "x", "tau"):
        assert co[key].shape == ref[key].shape
        assert np.max(np.abs(co[key] - ref[key])) <= 1e-12, key
    assert np.array_equal(co["flags"], ref["flags"])
    assert sil.summary["final_position_error"] < 1e-3  # a run that converged


def test_a_gain_is_tunable_between_steps_and_a_fixed_parameter_is_not(fmus):
    """Doubling alpha at 1 s changes the torques from there on (not before); setting ts
    in step mode is refused by the FMU."""
    base = _cosimulate(fmus, "double", 1.5)

    def tune(k, ctrl):
        if k == 200:
            ctrl.fmu.setReal([ctrl.vr["alpha"]], [2 * 20.0])

    tuned = _cosimulate(fmus, "double", 1.5, tune)
    assert np.array_equal(base["tau"][:200], tuned["tau"][:200])
    assert np.max(np.abs(base["tau"][201:] - tuned["tau"][201:])) > 1e-6

    def fixed(k, ctrl):
        if k == 3:
            ctrl.fmu.setReal([ctrl.vr["ts"]], [0.01])

    with pytest.raises(FMICallException, match="fmi2SetReal failed"):
        _cosimulate(fmus, "double", 0.05, fixed)


def test_a_matrix_scale_tunes_the_matrix_it_multiplies(fmus):
    """K_scale = 2 and Gamma_d_scale = 0 from 1 s on: the torques part from the run
    without from there (not before), the estimates hold still from there, and a negative
    scale stops the FMU with a message."""
    def scaled(k, ctrl):
        if k == 200:
            ctrl.fmu.setReal([ctrl.vr["K_scale"], ctrl.vr["Gamma_d_scale"]], [2.0, 0.0])

    a = _cosimulate(fmus, "double", 1.5, scaled)
    base = _cosimulate(fmus, "double", 1.5)
    assert np.array_equal(a["tau"][:200], base["tau"][:200])
    assert np.max(np.abs(a["tau"][201:] - base["tau"][201:])) > 1e-6
    assert np.all(a["a_d_hat"][201:] == a["a_d_hat"][201])

    def refused(k, ctrl):
        if k == 3:
            ctrl.fmu.setReal([ctrl.vr["K_scale"]], [-1.0])

    with pytest.raises(FMICallException, match="fmi2DoStep failed"):
        _cosimulate(fmus, "double", 0.05, refused)


def test_the_controller_refuses_a_step_that_is_not_its_period(fmus):
    ctrl = Slave(fmus[("controller", "double")], "c")
    ctrl.fmu.exitInitializationMode()
    with pytest.raises(FMICallException, match="fmi2DoStep failed"):
        ctrl.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)


def test_a_config_file_sets_the_start_values(tmp_path):
    cfg = tmp_path / "rv.json"
    # Kp, not K: a K that is not symmetric is refused (the test after the next)
    cfg.write_text(json.dumps({"alpha": 7.5, "Kp": [[2, 0, 0], [0, 3, 0], [0, 1, 4]]}))
    out = tmp_path / "c.fmu"
    code, text = _make(tmp_path, PLANAR3, "--part", "controller", "--config", cfg,
                       "--out", out)
    assert code == 0, text
    by = {v.name: v for v in read_model_description(str(out)).modelVariables}
    assert float(by["alpha"].start) == 7.5
    # rows in the file, column-major in the controller: K[3,2] is row 3, column 2
    assert float(by["Kp[3,2]"].start) == 1.0 and float(by["Kp[2,3]"].start) == 0.0


@pytest.mark.parametrize("args,needle", [
    (["--part", "nonsense"], "nonsense"),
    (["--part", "plant", "--precision", "float"], "double only"),
    (["--part", "plant", "--config", "{cfg}"], "the plant takes none"),
    (["--part", "controller", "--config", "{bad}"], "unknown config fields"),
    (["--part", "controller", "--config", "{short}"], "K takes 9 finite numbers"),
    (["--part", "controller", "--config", "{junk}"], "not a readable JSON config"),
    (["--part", "controller", "--config", "{negative}"], "K is not symmetric positive definite"),
    (["--part", "controller", "--config", "{skew}"], "K is not symmetric positive definite"),
    (["--part", "controller", "--out", "{dir}/x.zip"], "ends in .fmu"),
    (["--part", "controller", "--out", "{exists}"], "exists; choose another --out"),
])
def test_bad_requests_get_a_clear_error(tmp_path, args, needle):
    files = {"cfg": "{}", "bad": '{"nonsense": 1}', "short": '{"K": [1, 2]}',
             "junk": "{not json", "negative": '{"K": [[-1, 0, 0], [0, -1, 0], [0, 0, -1]]}',
             "skew": '{"K": [[1, 5, 0], [0, 1, 0], [0, 0, 1]]}'}
    for name, text in files.items():
        (tmp_path / f"{name}.json").write_text(text)
    (tmp_path / "exists.fmu").write_text("mine")
    fill = {**{k: str(tmp_path / f"{k}.json") for k in files}, "dir": str(tmp_path),
            "exists": str(tmp_path / "exists.fmu")}
    args = [a.format(**fill) for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "o.fmu")]
    code, text = _make(tmp_path, PLANAR3, *args)
    assert code == 2, text
    assert needle in text and "Traceback" not in text
    assert (tmp_path / "exists.fmu").read_text() == "mine"  # never replaced


def test_a_folder_that_is_not_a_package_or_has_no_plant(tmp_path):
    code, text = _make(tmp_path, tmp_path, "--part", "plant", "--out", tmp_path / "p.fmu")
    assert code == 2 and "not a generated package" in text
    # a package copy without its plant step
    import shutil

    pkg = tmp_path / "pkg"
    shutil.copytree(PLANAR3, pkg)
    (pkg / "plant_step.c").unlink()
    code, text = _make(tmp_path, pkg, "--part", "plant", "--out", tmp_path / "p.fmu")
    assert code == 2 and "has no plant step" in text
    assert not (tmp_path / "p.fmu").exists()


def test_export_config_json_feeds_the_controller_fmu(tmp_path):
    """hil-run export-config --format json writes what codegen fmu --config reads: the
    FMU's start values are the scenario's config, entry for entry (doubles)."""
    from hil_runner.cli import main as hil_run

    res = CliRunner().invoke(hil_run, ["export-config", "--robot", str(PLANAR3),
                                       "--scenario", "paper", "--controller", "rvs",
                                       "--format", "json", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    cfg = tmp_path / "planar3_rvs_config.json"
    out = tmp_path / "rvs.fmu"
    code, text = _make(tmp_path, PLANAR3, "--part", "controller", "--config", cfg,
                       "--out", out)
    assert code == 0, text
    pkg = load_package(PLANAR3)
    want = load_scenario(resolve_scenario("paper"), pkg).configs["rvs"]
    by = {v.name: v for v in read_model_description(str(out)).modelVariables}
    assert int(by["kind"].start) == pkg.manifest["controller"]["kinds"]["rvs"]
    K = np.asarray(want.K, dtype=float)
    Gd = np.asarray(want.Gamma_d, dtype=float)
    for i in range(3):
        for j in range(3):
            assert float(by[f"K[{i + 1},{j + 1}]"].start) == K[i, j]
    assert float(by["Gamma_d[2,2]"].start) == Gd[1, 1]
    assert float(by["alpha"].start) == float(want.alpha)
    # a config of another robot is refused
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"robot": "puma560", "config": {}}))
    code, text = _make(tmp_path, PLANAR3, "--part", "controller", "--config", other,
                       "--out", tmp_path / "o.fmu")
    assert code == 2 and "config of 'puma560'" in text


def test_two_plant_instances_in_two_threads_step_as_they_do_alone(fmus):
    """One FMU binary, two instances (modelDescription allows several): stepped at once
    in two threads, each gives the numbers it gives alone. The work arrays were
    file-static, shared by every instance (4 of 5 threaded repeats differed)."""
    import threading

    path = fmus[("plant", "double")]
    md = read_model_description(str(path))
    unzipped = extract(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = load_package(PLANAR3).n
    tau_vr = [vr[f"tau[{i + 1}]"] for i in range(n)]
    q_vr = [vr[f"q[{i + 1}]"] for i in range(n)]

    def run(name: str, seed: int, out: dict, start: threading.Barrier | None) -> None:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        taus = np.random.default_rng(seed).uniform(-0.1, 0.1, (300, n))
        if start is not None:
            start.wait()
        qs = []
        for k, tau in enumerate(taus):
            fmu.setReal(tau_vr, list(tau))
            fmu.doStep(currentCommunicationPoint=k * 0.05, communicationStepSize=0.05)
            qs.append(fmu.getReal(q_vr))
        fmu.terminate()
        fmu.freeInstance()
        out[name] = np.array(qs)

    alone: dict = {}
    run("a", 1, alone, None)
    run("b", 2, alone, None)
    assert not np.array_equal(alone["a"], alone["b"])  # the two runs are not the same
    for _ in range(4):  # 0.05 s steps keep both threads in the C: shared arrays differed
        together: dict = {}
        start = threading.Barrier(2)
        threads = [threading.Thread(target=run, args=(name, seed, together, start))
                   for name, seed in (("a", 1), ("b", 2))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        for name in ("a", "b"):
            assert np.array_equal(together[name], alone[name]), name


def _diagonal(k: int, value: float) -> list[float]:
    return [value if i % (k + 1) == 0 else 0.0 for i in range(k * k)]


@pytest.mark.parametrize(("name", "value", "needle"), [
    ("K", _diagonal(3, -5.0), "K is not symmetric positive definite"),
    ("K", [1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "K is not symmetric positive definite"),
    ("kind", 7, "kind names no law"),
    ("damping", 0.0, "damping is not > 0"),
])
def test_initialisation_names_what_the_controller_refuses(fmus, capsys, name, value, needle):
    """The FMU's refusal names the field (it said 'check ts, the gains and the boxes'),
    and K (W for RVS) must be symmetric positive definite (-K was accepted)."""
    ctrl = Slave(fmus[("controller", "double")], "c")
    if name == "kind":
        ctrl.fmu.setInteger([ctrl.vr["kind"]], [value])
    elif isinstance(value, list):
        names = sorted((v for v in ctrl.vr if v.startswith(f"{name}[")), key=ctrl.vr.get)
        ctrl.fmu.setReal([ctrl.vr[v] for v in names], value)
    else:
        ctrl.fmu.setReal([ctrl.vr[name]], [value])
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed"):
        ctrl.fmu.exitInitializationMode()
    assert needle in capsys.readouterr().out


def test_a_matrix_set_mid_run_is_refused_its_scale_is_not(fmus, capsys):
    """K is fixed in step mode (a -5 I set there once ran): setting its entries mid-run
    is refused by setReal, naming why; its scale is the tunable (tested above)."""
    def tune(k, ctrl):
        if k == 5:
            names = sorted((v for v in ctrl.vr if v.startswith("K[")), key=ctrl.vr.get)
            ctrl.fmu.setReal([ctrl.vr[v] for v in names], _diagonal(3, -5.0))

    with pytest.raises(FMICallException, match="fmi2SetReal failed"):
        _cosimulate(fmus, "double", 0.1, tune)
    assert "a fixed parameter is set before initialisation only" in capsys.readouterr().out


TUNABLES = ("alpha", "beta", "K_scale", "Gamma_d_scale", "Gamma_k_scale")


@settings(FUZZ, max_examples=max(30, FUZZ.max_examples // 12))
@given(name=st.sampled_from(TUNABLES), precision=st.sampled_from(["double", "float"]),
       value=st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.sampled_from([0.0, -0.0, -1.0, 5e-324, 1e-300, 1e38, 3.5e38, 1e308])))
def test_any_tunable_value_mid_run_is_refused_or_stays_finite(fmus, capsys, name, precision,
                                                               value):
    """A tunable set to any number between steps: the FMU refuses it (setReal or the
    next doStep fails, its log says why) or every torque stays finite (a float build
    given 1e308 must not turn it into inf)."""
    def tune(k, ctrl):
        if k == 3:
            ctrl.fmu.setReal([ctrl.vr[name]], [value])

    try:
        run = _cosimulate(fmus, precision, 0.05, tune)
    except FMICallException as exc:
        assert "fmi2SetReal failed" in str(exc) or "fmi2DoStep failed" in str(exc)
        assert name in capsys.readouterr().out
        return
    assert np.all(np.isfinite(run["tau"])) and np.all(np.isfinite(run["a_d_hat"]))
