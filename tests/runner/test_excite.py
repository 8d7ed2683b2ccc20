"""The fourier trajectory and hil-run excite: x_d and its rates against finite
differences, the loader's refusals, and the whole way from a designed excitation to
identified parameters (which the base circle cannot give)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT

from hil_runner.cli import main
from hil_runner.identify import identify, load_samples
from hil_runner.package import load_package
from hil_runner.scenario import Fourier, ScenarioError, load_scenario

PLANAR3 = ROOT / "generated" / "planar3"
PUMA = ROOT / "generated" / "puma560"
SCARA4 = ROOT / "generated" / "scara4"

FOURIER = """name: f
robot: {robot}
ts: 0.005
duration: 2.0
trajectory:
  type: fourier
  period: 4.0
  center: {center}
  sine: {sine}
  cosine: {cosine}
gains: auto
"""


def _write(tmp_path, robot: str, center, sine, cosine, name: str = "f.yaml"):
    path = tmp_path / name
    path.write_text(FOURIER.format(robot=robot, center=list(center), sine=sine,
                                   cosine=cosine))
    return path


@pytest.mark.parametrize("robot,center", [
    ("planar3", [1.2, -1.7, 2.0]),          # task x, y, phi: as many joints as coordinates
    ("puma560", [0.1, 0.6, -1.2, 0.2, 0.5, 0.1]),  # a position task: redundant
])
def test_x_d_and_its_rates_are_finite_differences_of_each_other(tmp_path, robot, center):
    pkg = load_package(ROOT / "generated" / robot)
    rng = np.random.default_rng(3)
    n = len(center)
    sine, cosine = (np.round(0.1 * rng.uniform(-1, 1, (n, 3)), 4).tolist() for _ in "sc")
    sc = load_scenario(_write(tmp_path, robot, center, sine, cosine), pkg)
    tr = sc.trajectory
    assert isinstance(tr, Fourier)
    h = 1e-5
    for t in (0.0, 0.37, 1.9, 3.3):
        q, q_dot, q_ddot = tr.joints(t)
        x, x_dot, x_ddot = tr(t)
        qp, qm = tr.joints(t + h), tr.joints(t - h)
        np.testing.assert_allclose((qp[0] - qm[0]) / (2 * h), q_dot, atol=1e-8)
        np.testing.assert_allclose((qp[1] - qm[1]) / (2 * h), q_ddot, atol=1e-8)
        xp, xm = tr(t + h), tr(t - h)
        np.testing.assert_allclose((xp[0] - xm[0]) / (2 * h), x_dot, atol=1e-8)
        np.testing.assert_allclose((xp[1] - xm[1]) / (2 * h), x_ddot, atol=1e-7)
        # the task path is the plant's forward kinematics of q_d
        np.testing.assert_allclose(x, np.ravel(pkg.plant.fk(q)), atol=1e-15)
    # the run starts on q_d(0), moving with it
    np.testing.assert_allclose(sc.q0, tr.joints(0.0)[0], atol=1e-12)
    J = np.asarray(pkg.plant.jacobian(sc.q0))
    np.testing.assert_allclose(J @ sc.q_dot0, tr(0.0)[1], atol=1e-10)
    # batched joints() equal one time at a time
    times = np.array([0.0, 0.37, 1.9])
    np.testing.assert_allclose(tr.joints(times)[2][1], tr.joints(0.37)[2], rtol=1e-14)


S = "sine: [[0.1], [0.1], [0.1]]"
C = "cosine: [[0.0], [0.05], [0.0]]"
FAST = "[" + "0.0, " * 19 + "0.7]"  # the 20th harmonic of 0.25 Hz: 22 rad/s at 0.7 rad
BAD = [
    (S, "sine: [[0.1], [0.1]]", "expected 3 rows"),
    (S, "sine: [[0.1, 0.2], [0.1], [0.1, 0.2]]", "sine[1]"),
    (C, "cosine: [[0.1, 0.2], [0.1, 0.2], [0.1, 0.2]]", "2 harmonics, but sine has 1"),
    ("period: 4.0", "period: 0.0", "period"),
    ("period: 4.0", "period: 0.01", "turns"),
    ("center: [1.2, -1.7, 2.0]", "center: [3.1, -1.7, 2.0]", "outside its limits"),
    (S + "\n  " + C, f"sine: [{FAST}, {FAST}, {FAST}]\n  cosine: [{FAST}, {FAST}, {FAST}]",
     "velocity limit"),
    ("type: fourier", "type: fourier\n  radius: 0.1", "radius"),
    (S, "sine: [[nan], [0.1], [0.1]]", "sine"),
    (S, "sine: []", "expected 3 rows"),
    (S, "sine: 0.1", "expected 3 rows"),
    (S, "sine: [[0.1], [0.1], [0.1]]\n  sine: [[0.2], [0.1], [0.1]]", "sine"),
    ("  center: [1.2, -1.7, 2.0]\n", "", "center: required"),
]


@pytest.mark.parametrize("old,new,words", BAD, ids=range(len(BAD)))
def test_a_bad_fourier_trajectory_is_refused_with_where_and_why(tmp_path, old, new, words):
    pkg = load_package(PLANAR3)
    text = FOURIER.format(robot="planar3", center=[1.2, -1.7, 2.0],
                          sine=[[0.1], [0.1], [0.1]], cosine=[[0.0], [0.05], [0.0]])
    assert old in text
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, pkg)
    message = "\n".join(info.value.problems)
    assert words in message and "trajectory" in message, message
    assert all(p.startswith(str(path)) for p in info.value.problems), message


def _identify(run, pkg, tmp_path, noise: float = 0.0):
    s = load_samples([run], pkg)
    s.tau = s.tau + np.random.default_rng(1).normal(0.0, noise, s.tau.shape) if noise \
        else s.tau
    return identify(pkg, s, "wls", tmp_path / "build")


def test_excite_gives_a_scenario_from_which_identify_recovers_every_parameter(tmp_path):
    """The paper's circle holds phi, so the nominal motion leaves Izz_3 and hx_3
    undetermined (the report says so); the excitation excite designs about the same
    start, run in SIL by the same controller and gains, gives every base parameter
    back, and with torque noise with standard deviations well under the circle run's."""
    r = CliRunner()
    out = tmp_path / "exc.yaml"
    res = r.invoke(main, ["excite", "--robot", str(PLANAR3), "--scenario", "paper",
                          "--out", str(out), "--harmonics", "3", "--period", "4",
                          "--periods", "2", "--max-iterations", "30"])
    assert res.exit_code == 0, res.output
    report = (tmp_path / "exc-report.md").read_text()
    assert (tmp_path / "exc.png").stat().st_size > 10_000
    rows = {ln.split("|")[1].strip(): ln for ln in report.splitlines() if ln.startswith("| p")}
    assert "unexcited" in rows["p3"] and "unexcited" in rows["p9"], report
    pkg = load_package(PLANAR3)
    sc = load_scenario(out, pkg)
    assert isinstance(sc.trajectory, Fourier) and sc.duration == 8.0
    np.testing.assert_allclose(sc.q_dot0, 0.0, atol=1e-9)  # starts at rest
    base = load_scenario(ROOT / "scenarios" / "paper.yaml", pkg)
    for kind in ("rv", "rvs"):  # the base's gains, frozen
        for name in ("K", "alpha", "Gamma_d", "Gamma_k"):
            np.testing.assert_allclose(getattr(sc.configs[kind], name),
                                       getattr(base.configs[kind], name), rtol=1e-15)
    runs = {}
    for name in ("exc", "paper"):
        runs[name] = tmp_path / f"run-{name}"
        res = r.invoke(main, ["sil", "--robot", str(PLANAR3), "--scenario",
                              str(out) if name == "exc" else "paper", "--controller", "rv",
                              "--out", str(runs[name]), "--figures", "none", "-q"])
        assert res.exit_code == 0, res.output
    truth = np.array([float(e["value"]) for e in pkg.manifest["a_d"]])
    got = _identify(runs["exc"], pkg, tmp_path)
    # noise-free data: what is left is the filters' and the differentiation's error
    assert np.max(np.abs(got.values - truth) / np.abs(truth)) < 5e-3, got.values / truth
    # validated on the circle run, which was not fitted: the torque it predicts there
    ident = tmp_path / "id.yaml"
    res = r.invoke(main, ["identify", str(runs["exc"]), "--robot", str(PLANAR3), "--out",
                          str(ident), "--validate", str(runs["paper"])])
    assert res.exit_code == 0, res.output
    import yaml

    check = yaml.safe_load(ident.read_text())["validation"]
    assert max(check["relative"].values()) < 1e-3, check
    assert (tmp_path / "id-validation.png").stat().st_size > 10_000
    # IV takes its instruments from the run's scenario: q_d itself here
    s = load_samples([runs["exc"]], pkg, reference=True)
    np.testing.assert_allclose(s.reference[0], sc.trajectory.joints(s.t)[0], rtol=0, atol=0)
    got = identify(pkg, s, "iv", tmp_path / "build")
    assert np.max(np.abs(got.values - truth) / np.abs(truth)) < 5e-3, got.values / truth
    # the same torque noise on both runs (the circle's is the longer, 10 s against 8 s)
    std = {k: _identify(v, pkg, tmp_path, 0.005).std / np.abs(truth) for k, v in runs.items()}
    # the worst-determined parameter, and those the circle's own motion leaves out
    # (its run's transients excite them a little), each three times better
    assert np.max(std["paper"]) > 3 * np.max(std["exc"]), std
    for j in (2, 8):  # p3, p9
        assert std["paper"][j] > 3 * std["exc"][j], (j, std)


def test_excite_refuses_before_writing(tmp_path):
    r = CliRunner()
    out = tmp_path / "exc.yaml"
    out.write_text("mine\n")
    res = r.invoke(main, ["excite", "--robot", str(PLANAR3), "--scenario", "paper",
                          "--out", str(out)])
    assert res.exit_code == 2 and "exists" in res.output
    assert out.read_text() == "mine\n"
    fresh = tmp_path / "fresh.yaml"
    res = r.invoke(main, ["excite", "--robot", str(PLANAR3), "--scenario", "paper",
                          "--out", str(fresh), "--harmonics", "32", "--period", "0.5"])
    assert res.exit_code == 2 and "lengthen --period" in res.output, res.output
    res = r.invoke(main, ["excite", "--robot", str(PLANAR3), "--scenario",
                          str(ROOT / "scenarios" / "planar3-excite.yaml"), "--out", str(fresh)])
    assert res.exit_code == 2 and "already a Fourier series" in res.output, res.output
    assert not fresh.exists() and not (tmp_path / "fresh-report.md").exists()
    for bad in (["--share", "0"], ["--harmonics", "0"], ["--criterion", "max"]):
        res = r.invoke(main, ["excite", "--robot", str(PLANAR3), "--scenario", "paper",
                              "--out", str(fresh), *bad])
        assert res.exit_code == 2, (bad, res.output)
    assert not any(p.name.startswith("fresh") for p in tmp_path.iterdir())


def test_hold_estimates_writes_gamma_d_zero_and_the_rest_of_the_base(tmp_path):
    """--hold-estimates: the written scenario's dynamic adaptation rates are zero, every
    other gain the base's; the report says so, and its fastest joint is the SIL run's."""
    out = tmp_path / "exc.yaml"
    res = CliRunner().invoke(main, ["excite", "--robot", str(SCARA4), "--scenario",
                                    "scara4-circle", "--out", str(out), "--harmonics", "3",
                                    "--period", "4", "--max-iterations", "30",
                                    "--hold-estimates"])
    assert res.exit_code == 0, res.output
    pkg = load_package(SCARA4)
    sc = load_scenario(out, pkg)
    base = load_scenario(ROOT / "scenarios" / "scara4-circle.yaml", pkg)
    for kind in ("rv", "rvs"):
        assert not np.any(sc.configs[kind].Gamma_d) and np.any(base.configs[kind].Gamma_d)
        for name in ("K", "alpha", "Gamma_k"):
            np.testing.assert_array_equal(getattr(sc.configs[kind], name),
                                          getattr(base.configs[kind], name))
    report = (tmp_path / "exc-report.md").read_text()
    assert "its dynamic estimates held (Gamma_d 0)" in report, report
    from hil_runner.runs import controller, run

    log = run(pkg, sc, controller(pkg, sc, "rv")).log
    fastest = np.max(np.abs(log.q_dot), axis=0)
    limits = np.array([j["velocity_limit"] for j in pkg.manifest["joints"]])
    i = int(np.argmax(fastest / limits))
    name = pkg.manifest["joints"][i]["name"]
    assert f"nearest its velocity limit: {name}, at most {fastest[i]:.3g}" in report, report


def test_a_joint_outrunning_its_limit_in_the_loop_shrinks_the_design(tmp_path, monkeypatch):
    """The closed-loop check holds the tracked run to the velocity limits, not only to
    staying bounded: with limits under what any SIL run reaches, every try is shrunk,
    each told why, and at the end the reason names the joints and the ways out; the
    command writes the scenario, its report and figure all the same (a design is not
    thrown away) and exits 2 saying so."""
    from hil_runner.identify import excite as ex
    from hil_runner.identify import excite_check as check

    pkg = load_package(PLANAR3)
    base = load_scenario(ROOT / "scenarios" / "paper.yaml", pkg)
    d = ex.design(pkg, base, 3, 4.0, "cond", 0, 30)
    told: list[str] = []
    # the design kept its own limits; only the loop's check sees these
    monkeypatch.setattr(check, "speed_limits", lambda p: np.full(p.n, 1e-3))
    last, text, tracked, failed = check.tracked_design(
        pkg, base, d, "exc", 1, "rv", tmp_path / "check.yaml", told.append)
    # (the full design diverges first: a position error over the stop's)
    assert len(told) == ex.TRIES and "joint speeds over their limits" in told[-1], told
    assert "link1" in told[-1] and "(limit 0.001)" in told[-1], told[-1]
    assert "did not track" in failed and told[-1] in failed and "--hold-estimates" in failed
    assert "trajectory:" in text and last.shrunk < 1
    assert not (tmp_path / "check.yaml").exists()
    # held, the hint is not repeated
    *_, failed = check.tracked_design(pkg, base, d, "exc", 1, "rv", tmp_path / "check.yaml",
                                      hold=True)
    assert "--hold-estimates" not in failed, failed
    # the command: files written, exit 2, the reason said
    out = tmp_path / "exc.yaml"
    res = CliRunner().invoke(main, ["excite", "--robot", str(PLANAR3), "--scenario", "paper",
                                    "--harmonics", "3", "--period", "4", "--max-iterations",
                                    "30", "--out", str(out)])
    assert res.exit_code == 2 and "written all the same" in res.output, res.output
    for f in (out, tmp_path / "exc-report.md", tmp_path / "exc.png"):
        assert f.is_file(), f
    assert "closed-loop check failed" in (tmp_path / "exc-report.md").read_text()


def test_the_shipped_excitation_runs_on_the_host_firmware_as_in_float_sil(tmp_path):
    """PIL sends x_d every period, whatever the trajectory: over 1 s of planar3-excite
    the host firmware's run equals float SIL bit for bit; the board cannot compute a
    Fourier x_d itself, and --on-target-trajectory says so before anything starts."""
    r = CliRunner()
    runs = {}
    for mode, extra in (("pil", []), ("sil", ["--precision", "float"])):
        runs[mode] = tmp_path / mode
        res = r.invoke(main, [mode, "--robot", str(PLANAR3), "--scenario", "planar3-excite",
                              "--controller", "rv", "--duration", "1", "--out",
                              str(runs[mode]), "--figures", "none", "-q", *extra])
        assert res.exit_code == 0, res.output
    with np.load(runs["pil"] / "log.npz") as a, np.load(runs["sil"] / "log.npz") as b:
        for key in b.files:
            assert np.array_equal(a[key], b[key]), key
    res = r.invoke(main, ["pil", "--robot", str(PLANAR3), "--scenario", "planar3-excite",
                          "--on-target-trajectory", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "not one" in res.output, res.output
    assert not (tmp_path / "x").exists()


def test_iv_finds_the_scenario_of_a_run_made_from_another_folder(tmp_path, monkeypatch):
    """summary.json used to keep --scenario as typed (relative to where sil ran), so IV
    run from any other folder could not find the scenario it takes its instruments
    from."""
    made, elsewhere = tmp_path / "made", tmp_path / "elsewhere"
    made.mkdir()
    elsewhere.mkdir()
    (made / "s.yaml").write_text((ROOT / "scenarios" / "planar3-excite.yaml").read_text())
    monkeypatch.chdir(made)
    res = CliRunner().invoke(main, ["sil", "--robot", str(PLANAR3), "--scenario", "s.yaml",
                                    "--duration", "3", "--out", "run", "--figures", "none",
                                    "-q"])
    assert res.exit_code == 0, res.output
    monkeypatch.chdir(elsewhere)
    pkg = load_package(PLANAR3)
    s = load_samples([tmp_path / "made" / "run"], pkg, reference=True)
    sc = load_scenario(made / "s.yaml", pkg)
    np.testing.assert_array_equal(s.reference[0], sc.trajectory.joints(s.t)[0])


@pytest.mark.parametrize("where", ["missing/exc.yaml", "a-file/exc.yaml", "."])
def test_an_out_that_cannot_be_written_is_refused_before_the_design(tmp_path, where):
    """excite --out into a missing folder failed only after the 40 s design."""
    (tmp_path / "a-file").write_text("mine")
    res = CliRunner().invoke(main, ["excite", "--robot", str(PLANAR3), "--scenario",
                                    str(ROOT / "scenarios" / "paper.yaml"),
                                    "--out", str(tmp_path / where)])
    assert res.exit_code == 2, res.output
    assert "designing" not in res.output and "Traceback" not in res.output
    assert ("does not exist" in res.output or "is a file" in res.output
            or "is a folder" in res.output or "is a directory" in res.output), res.output
    assert (tmp_path / "a-file").read_text() == "mine"


def test_the_excitation_keeps_the_base_scenarios_plane_and_says_what_held_it(tmp_path):
    """puma560-circle draws its circle in the y-z plane: the written excitation keeps
    those axes for its figures (it fell back to x-y), and the design names the limits
    its optimum sits on."""
    from hil_runner.identify import excite as ex
    from hil_runner.identify.excite_scenario import scenario_text

    pkg = load_package(ROOT / "generated" / "puma560")
    base = load_scenario(ROOT / "scenarios" / "puma560-circle.yaml", pkg)
    d = ex.design(pkg, base, 2, 4.0, "cond", 0, 15)
    assert tuple(d.trajectory.axes) == tuple(base.trajectory.axes) == (1, 2)
    path = tmp_path / "exc.yaml"
    path.write_text(scenario_text(base, d, "exc", 1, hold=True))
    assert "axes: [y, z]" in path.read_text()
    assert tuple(load_scenario(path, pkg).trajectory.axes) == (1, 2)
    assert isinstance(d.binding, list) and np.isfinite(d.start)


def test_excite_into_a_missing_folder_is_refused_before_the_design(tmp_path):
    """--out under a folder that does not exist failed only after the 40 s design."""
    res = CliRunner().invoke(main, ["excite", "--robot", str(PLANAR3), "--scenario", "paper",
                                    "--out", str(tmp_path / "nope" / "exc.yaml")])
    assert res.exit_code == 2 and "does not exist" in res.output, res.output
    assert "iteration" not in res.output  # refused before designing
    assert not (tmp_path / "nope").exists()


def test_the_closed_loop_check_runs_a_few_periods_whatever_periods_asks(tmp_path):
    """--periods 1000 made the check a 6-minute run with no word: it runs the written
    scenario's first CHECK_PERIODS periods, and the report says how long."""
    from hil_runner.identify import excite as ex
    from hil_runner.identify import excite_check as check
    from hil_runner.identify.excite_report import report

    pkg = load_package(PLANAR3)
    base = load_scenario(ROOT / "scenarios" / "paper.yaml", pkg)
    d = ex.design(pkg, base, 2, 4.0, "cond", 0, 10)
    d, text, tracked, failed = check.tracked_design(pkg, base, d, "exc", 1000, "rv",
                                                    tmp_path / "check.yaml")
    assert "duration: 4000.0" in text
    assert tracked.seconds <= check.CHECK_PERIODS * 4.0 + 1e-9, tracked.seconds
    assert f"over its first {tracked.seconds:.4g} s" in report(pkg, "paper", d, tracked)
