"""hil-run identify against truths it did not make: torques of a known arm computed by
the model API (its Newton-Euler), along an exciting multi-sine motion, written as a
user's CSV (t, q, tau; q_dot and q_ddot left to the identifier's filters). Noise-free,
the spec's a_d comes back; with torque noise, the spread of the estimates over repeated
draws is what the reported standard deviations say; bad data gets a clear error."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT
from reallog import plain_csv as _csv

from hil_runner.cli import main
from hil_runner.identify import identify, load_samples
from hil_runner.model import load_model
from hil_runner.package import RunnerError, load_package
from hil_runner.scenario import load_scenario

PLANAR3 = ROOT / "generated" / "planar3"
PUMA = ROOT / "generated" / "puma560"


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    build = tmp_path_factory.mktemp("build")
    return load_package(PLANAR3), load_model(PLANAR3, build), build


def _motion(m, seconds=4.0, rate=500.0, seed=0):
    """A multi-sine per joint (Swevers' kind of excitation): three harmonics of 0.25 Hz
    with random phases, and its exact derivatives."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1 / rate)
    q, qd, qdd = (np.zeros((len(t), m.n)) for _ in range(3))
    for j in range(m.n):
        for k, amp in zip((1, 2, 3), (0.8, 0.4, 0.2), strict=True):
            w, ph = 2 * np.pi * 0.25 * k, rng.uniform(0, 2 * np.pi)
            q[:, j] += amp * np.sin(w * t + ph)
            qd[:, j] += amp * w * np.cos(w * t + ph)
            qdd[:, j] -= amp * w * w * np.sin(w * t + ph)
    return t, q, qd, qdd


def test_noise_free_torques_give_back_the_spec_parameters(arm, tmp_path):
    pkg, m, build = arm
    t, q, qd, qdd = _motion(m)
    tau = m.inverse_dynamics(q, qd, qdd)
    src = _csv(tmp_path / "log.csv", t, q, tau)
    s = load_samples([src], pkg, cutoff=50.0)
    for method in ("ols", "wls"):
        got = identify(pkg, s, method, build)
        assert np.max(got.relative_error(m.a_d)) < 2e-3, (method, got.relative_error(m.a_d))
        assert got.condition < 1e4


def test_a_cutoff_near_the_motion_still_gives_back_the_spec_parameters(arm, tmp_path):
    """Parallel filtering: with the cutoff (4 Hz) just above the motion's highest
    harmonic (2.5 Hz), where the filter already shapes the motion, tau = H a still holds
    after filtering, since H's columns go through tau's own linear filter. (H of q
    filtered at the cutoff, as identify did before, was 100 % off here, its residual 2-5
    % of the torque.)"""
    pkg, m, build = arm
    rate, rng = 500.0, np.random.default_rng(3)
    t = np.arange(0.0, 6.0, 1 / rate)
    q, qd, qdd = (np.zeros((len(t), m.n)) for _ in range(3))
    for j in range(m.n):
        for f, amp in ((0.5, 0.6), (1.5, 0.3), (2.5, 0.15)):
            w, ph = 2 * np.pi * f, rng.uniform(0, 2 * np.pi)
            q[:, j] += amp * np.sin(w * t + ph)
            qd[:, j] += amp * w * np.cos(w * t + ph)
            qdd[:, j] -= amp * w * w * np.sin(w * t + ph)
    tau = m.inverse_dynamics(q, qd, qdd)
    got = identify(pkg, load_samples([_csv(tmp_path / "fast.csv", t, q, tau)], pkg,
                                     cutoff=4.0), "ols", build)
    assert np.max(got.relative_error(m.a_d)) < 2e-3, got.relative_error(m.a_d)
    assert np.all(got.residual_rms < 5e-4 * np.sqrt(np.mean(tau ** 2, axis=0))), \
        got.residual_rms


def test_the_regressor_in_column_groups_and_chunks_is_the_same(arm, tmp_path, monkeypatch):
    """A long log's full-rate regressor is built a column group and a chunk of samples at
    a time (solve._parallel's memory bound): the same bits as all at once."""
    import hil_runner.identify.solve as solve

    pkg, m, build = arm
    t, q, qd, qdd = _motion(m, seed=4)
    s = load_samples([_csv(tmp_path / "log.csv", t, q, m.inverse_dynamics(q, qd, qdd))],
                     pkg, cutoff=20.0)
    whole = solve.regressor(pkg, s, build)
    monkeypatch.setattr(solve, "FULL_BYTES", 8 * len(t) * m.n * 2)  # two columns a group
    monkeypatch.setattr(solve, "FULL_CHUNK", 333)
    assert np.array_equal(solve.regressor(pkg, s, build), whole)
    assert whole.shape == (s.count * m.n, len(pkg.a_d_names))


@pytest.mark.parametrize("decimate", [None, 1])
def test_the_reported_spread_is_the_spread_over_noise_draws(arm, tmp_path, decimate):
    """30 draws of 2 % torque noise (per joint, of its RMS torque): each parameter's
    standard deviation over the draws is within [0.6, 1.6] of the one the fit reports
    (30 draws: the sample deviation itself is known to about 13 %), and its mean within
    4 standard errors of the truth; also with every sample kept (decimate 1), where
    neighbouring samples' filtered noise is nearly the same (rho_1 = 0.98) and
    deviations that took it as white came out 2.2 times too small."""
    pkg, m, build = arm
    t, q, qd, qdd = _motion(m, seed=1)
    tau0 = m.inverse_dynamics(q, qd, qdd)
    noise = 0.02 * np.sqrt(np.mean(tau0 ** 2, axis=0))
    rng = np.random.default_rng(7)
    est, std = [], []
    for k in range(30):
        tau = tau0 + rng.normal(0.0, noise, tau0.shape)
        src = _csv(tmp_path / f"d{k}.csv", t, q, tau)
        got = identify(pkg, load_samples([src], pkg, cutoff=50.0, decimate=decimate),
                       "wls", build)
        est.append(got.values)
        std.append(got.std)
    est, std = np.array(est), np.mean(std, axis=0)
    spread = est.std(axis=0, ddof=1)
    ratio = spread / std
    assert np.all((ratio > 0.6) & (ratio < 1.6)), ratio
    assert 0.8 < np.median(ratio) < 1.25, ratio
    bias = np.abs(est.mean(axis=0) - m.a_d)
    assert np.all(bias < 4 * spread / np.sqrt(len(est)) + 2e-3 * np.abs(m.a_d)), bias


def test_the_cli_writes_identified_yaml_a_scenario_starts_from(arm, tmp_path):
    pkg, m, _ = arm
    t, q, qd, qdd = _motion(m)
    src = _csv(tmp_path / "log.csv", t, q, m.inverse_dynamics(q, qd, qdd))
    out = tmp_path / "id.yaml"
    res = CliRunner().invoke(main, ["identify", str(src), "--robot", str(PLANAR3), "--out",
                                    str(out), "--cutoff", "50"])
    assert res.exit_code == 0, res.output
    assert "WLS on" in res.output and out.is_file()
    again = CliRunner().invoke(main, ["identify", str(src), "--robot", str(PLANAR3),
                                      "--out", str(out)])
    assert again.exit_code == 2 and "exists" in again.output  # never over a file
    scenario = (ROOT / "scenarios" / "paper.yaml").read_text().replace(
        "  a_d: {scale: 0.8}", f"  a_d: {{file: {out.name}}}")
    (tmp_path / "s.yaml").write_text(scenario)
    sc = load_scenario(tmp_path / "s.yaml", pkg)
    a_d0 = sc.configs["rv"].a_d0
    assert np.max(np.abs(a_d0 - m.a_d) / np.abs(m.a_d)) < 2e-3


@pytest.mark.parametrize("damage,needle", [
    ("nan", "non-finite values"),
    ("backwards", "t does not increase"),
    ("missing", "missing columns tau3"),
    ("short", "identification needs many more"),
    ("still", "does not excite"),
])
def test_bad_data_gets_a_clear_error(arm, tmp_path, damage, needle):
    pkg, m, build = arm
    t, q, qd, qdd = _motion(m, seconds=2.0)
    tau = m.inverse_dynamics(q, qd, qdd)
    if damage == "nan":
        tau[100, 1] = np.nan
    elif damage == "backwards":
        t = t.copy()
        t[50], t[51] = t[51], t[50]
    elif damage == "short":
        t, q, tau = t[:5], q[:5], tau[:5]
    elif damage == "still":  # held still: only gravity's parameters are seen
        q = np.tile(q[:1], (len(t), 1))
        tau = m.inverse_dynamics(q, 0 * q, 0 * q)
    src = _csv(tmp_path / "bad.csv", t, q, tau)
    if damage == "missing":
        text = src.read_text().splitlines()
        src.write_text("\n".join(",".join(r.split(",")[:-1]) for r in text) + "\n")
    with pytest.raises(RunnerError) as err:
        identify(pkg, load_samples([src], pkg, cutoff=50.0), "wls", build)
    assert needle in str(err.value), str(err.value)


def test_a_run_of_another_robot_is_refused(tmp_path):
    res = CliRunner().invoke(main, ["sil", "--robot", str(ROOT / "generated" / "scara4"),
                                    "--scenario", "scara4-circle", "--duration", "0.2",
                                    "--figures", "none", "-q", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["identify", str(tmp_path / "r"), "--robot", str(PLANAR3),
                                    "--out", str(tmp_path / "id.yaml")])
    assert res.exit_code == 2 and "is a run of 'scara4', not of 'planar3'" in res.output


def test_physically_consistent_wls_is_a_rigid_body(arm, tmp_path):
    """Torques of an arm that cannot exist (link 3's rotational inertia p3 = Izz_3 made
    negative): WLS follows the data to the negative value; PC-WLS returns link
    parameters whose pseudo-inertias have eigenvalues >= 0 (checked here with numpy,
    not by the solver), whose a_d reproduce p3 >= 0, and on the real arm's data it
    agrees with WLS."""
    pytest.importorskip("cvxpy", reason="cvxpy is not installed")
    from hil_runner.identify.consistent import pseudo_inertia, standard_map

    pkg, m, build = arm
    t, q, qd, qdd = _motion(m, seed=3)
    names = list(pkg.a_d_names)
    fake = m.a_d.copy()
    fake[names.index("p3")] *= -1.0
    tau = np.einsum("kij,j->ki", m.regressor(q, qd, qd, qdd), fake)
    s = load_samples([_csv(tmp_path / "fake.csv", t, q, tau)], pkg, cutoff=50.0)
    wls = identify(pkg, s, "wls", build)
    pc = identify(pkg, s, "pc-wls", build)
    assert wls.values[names.index("p3")] < 0
    A, pi_names = standard_map(pkg)
    pi = np.array([pc.standard[k] for k in pi_names])
    np.testing.assert_allclose(A @ pi, pc.values, rtol=1e-9, atol=1e-12)
    for j in range(pkg.n):
        J = pseudo_inertia(pi[10 * j:10 * j + 10])
        assert np.linalg.eigvalsh(J).min() >= -1e-9 * max(1.0, np.abs(J).max()), (j, J)
    assert pc.values[names.index("p3")] >= -1e-9
    # on data of the real arm the constraints are not active: the same fit as WLS
    real = m.inverse_dynamics(q, qd, qdd)
    s = load_samples([_csv(tmp_path / "real.csv", t, q, real)], pkg, cutoff=50.0)
    a_pc = identify(pkg, s, "pc-wls", build).values
    a_w = identify(pkg, s, "wls", build).values
    assert np.max(np.abs(a_pc - a_w) / np.abs(a_w)) < 1e-3


def test_physically_consistent_wls_equals_wls_on_an_arm_of_mixed_scales(tmp_path):
    """The PUMA 560's wrist inertias are 1e-4 of its shoulder's: on its noisy torques
    (1 % per joint, a multi-sine motion) PC-WLS, whose constraints the real arm does not
    meet, gives WLS's estimate within a tenth of WLS's standard deviation for every
    parameter (unscaled, the solver's absolute tolerances put the wrist 13-70 standard
    deviations off)."""
    pytest.importorskip("cvxpy", reason="cvxpy is not installed")
    build = tmp_path / "build"
    pkg, m = load_package(PUMA), load_model(PUMA, build)
    t, q, qd, qdd = _motion(m, seconds=8.0, seed=4)
    tau = m.inverse_dynamics(q, qd, qdd)
    tau = tau + np.random.default_rng(2).normal(0.0, 0.01 * np.sqrt(np.mean(tau ** 2, 0)),
                                                tau.shape)
    s = load_samples([_csv(tmp_path / "puma.csv", t, q, tau)], pkg, cutoff=10.0)
    wls = identify(pkg, s, "wls", build)
    pc = identify(pkg, s, "pc-wls", build)
    off = np.abs(pc.values - wls.values) / wls.std
    assert off.max() < 0.1, dict(zip(pkg.a_d_names, off.round(2), strict=True))


def test_calibration_recovers_the_lengths_and_their_spread(tmp_path):
    """The SCARA's uncertain lengths (a1, a2, tool_z) from 60 joint poses and tool
    positions measured with 0.1 mm noise (a laser tracker's CSV), against the plant's
    true forward kinematics: back within 4 of their reported standard deviations, which
    match the spread over 30 draws within [0.6, 1.6]; a scenario starts from the file."""
    from hil_runner.identify.calibrate import calibrate, load_poses

    scara = ROOT / "generated" / "scara4"
    pkg = load_package(scara)
    m = load_model(scara, tmp_path / "b")
    rng = np.random.default_rng(4)
    q = np.column_stack([rng.uniform(-2, 2, 60), rng.uniform(-2, 2, 60),
                         rng.uniform(0.0, 0.2, 60), rng.uniform(-3, 3, 60)])
    x_true = m.fk(q)[:, :3]
    est, std = [], []
    for k in range(30):
        x = x_true + rng.normal(0, 1e-4, x_true.shape)
        path = tmp_path / f"tracker{k}.csv"
        path.write_text("q1,q2,q3,q4,x,y,z\n" + "\n".join(
            ",".join(repr(float(v)) for v in row) for row in np.column_stack([q, x])) + "\n")
        c = calibrate(pkg, *load_poses([path], pkg), tmp_path / "b")
        est.append(c.values)
        std.append(c.std)
    est, std = np.array(est), np.mean(std, axis=0)
    assert np.all(np.abs(est[0] - m.a_k) < 4 * std), (est[0], m.a_k, std)
    ratio = est.std(axis=0, ddof=1) / std
    assert np.all((ratio > 0.6) & (ratio < 1.6)), ratio
    out = tmp_path / "lengths.yaml"
    res = CliRunner().invoke(main, ["calibrate", str(tmp_path / "tracker0.csv"), "--robot",
                                    str(scara), "--out", str(out)])
    assert res.exit_code == 0, res.output
    text = (ROOT / "scenarios" / "scara4-circle.yaml").read_text()
    assert "  a_k: {scale: [1.1, 0.9, 1.2]}" in text
    (tmp_path / "s.yaml").write_text(text.replace("  a_k: {scale: [1.1, 0.9, 1.2]}",
                                                  f"  a_k: {{file: {out.name}}}"))
    sc = load_scenario(tmp_path / "s.yaml", pkg)
    assert np.allclose(sc.configs["rv"].a_k0, est[0])


def _iv_draws(pkg, m, build, tmp_path, q_noise: float, draws: int = 12):
    """WLS and IV estimates (and IV's reported deviations) over noise draws: q with
    white noise of q_noise rad, tau with 5 mN m; q_ref the exact motion (a CSV's
    q_ref columns)."""
    t, q, qd, qdd = _motion(m, seed=2)
    tau0 = m.inverse_dynamics(q, qd, qdd)
    rng = np.random.default_rng(11)
    est, stds = {"wls": [], "iv": []}, {"wls": [], "iv": []}
    n = m.n
    head = (["t"] + [f"q{i + 1}" for i in range(n)] + [f"tau{i + 1}" for i in range(n)]
            + [f"q_ref{i + 1}" for i in range(n)])
    for k in range(draws):
        qm = q + rng.normal(0.0, q_noise, q.shape) if q_noise else q
        tau = tau0 + rng.normal(0.0, 0.005, tau0.shape)
        src = tmp_path / f"n{k}.csv"
        np.savetxt(src, np.column_stack([t, qm, tau, q]), delimiter=",",
                   header=",".join(head), comments="", fmt="%.17g")
        for method in est:
            got = identify(pkg, load_samples([src], pkg, cutoff=50.0,
                                             reference=method == "iv"), method, build)
            est[method].append(got.values)
            stds[method].append(got.std)
    bias = {k: np.abs(np.mean(v, axis=0) - m.a_d) / (np.std(v, axis=0, ddof=1)
                                                     / np.sqrt(len(v)))
            for k, v in est.items()}
    return (bias, np.std(est["iv"], axis=0, ddof=1) / np.mean(stds["iv"], axis=0),
            np.array(stds["iv"]) / np.array(stds["wls"]))


def test_instrumental_variables_remove_the_bias_of_noisy_joint_angles(arm, tmp_path):
    """q measured with 1 mrad of white noise: differentiated twice, its noise inflates
    the regressor, and least squares shrinks the inertia parameters towards zero (by
    tens of standard errors); IV with the exact motion as the reference is unbiased:
    over 12 draws its mean is within 4 standard errors of the truth for every
    parameter. Its reported deviations are then conservative (differentiated noise
    cancels over the record more than blocks of it show); with torque noise alone they
    are the spread, and, the residuals then being the filtered noise, they come from
    the same sandwich as WLS's: every draw's within 10 % of WLS's for every parameter
    (the jackknife's strayed about 22 % a draw)."""
    pkg, m, build = arm
    bias, spread_over_reported, _ = _iv_draws(pkg, m, build, tmp_path, 1e-3)
    assert np.max(bias["wls"]) > 20, bias["wls"]
    assert np.max(bias["iv"]) < 4, bias["iv"]
    assert np.all(spread_over_reported < 1.5), spread_over_reported
    _, spread_over_reported, iv_over_wls = _iv_draws(pkg, m, build, tmp_path, 0.0)
    assert np.all((spread_over_reported > 0.5) & (spread_over_reported < 2.0)), \
        spread_over_reported
    assert np.all(np.abs(iv_over_wls - 1) < 0.1), iv_over_wls
    # a reference that does not follow the motion (another motion altogether) is refused,
    # naming the joints, before it gives weak instruments
    t, q, qd, qdd = _motion(m, seed=2)
    n = m.n
    head = (["t"] + [f"q{i + 1}" for i in range(n)] + [f"tau{i + 1}" for i in range(n)]
            + [f"q_ref{i + 1}" for i in range(n)])
    other = tmp_path / "other.csv"
    np.savetxt(other, np.column_stack([t, q, m.inverse_dynamics(q, qd, qdd), q[::-1]]),
               delimiter=",", header=",".join(head), comments="", fmt="%.17g")
    with pytest.raises(RunnerError, match="does not follow the measured one on joint link1"):
        identify(pkg, load_samples([other], pkg, cutoff=50.0, reference=True), "iv", build)
    # without a reference there is nothing to take instruments from
    with pytest.raises(RunnerError, match="q_ref"):
        load_samples([_csv(tmp_path / "plain.csv", t, q, m.inverse_dynamics(q, qd, qdd))],
                     pkg, reference=True)


def test_iv_on_a_redundant_arms_run_takes_its_noise_free_twin_as_reference(tmp_path):
    """The PUMA (6 joints, a 3-coordinate task) on its circle with a 2^16-count encoder
    in the loop and a torque sensor's noise: x_d does not fix its joints, and the motion
    that tracks x_d with minimum-norm rates was refused as IV's reference (0.9 rad from
    the wrist's); the run re-run with ideal sensors follows it to 1e-4 rad, and IV's
    estimates are then the truth (the spec's, which the SIL plant is) within 4 of their
    reported deviations, as WLS's are."""
    import yaml

    pkg = load_package(PUMA)
    data = yaml.safe_load((ROOT / "scenarios" / "puma560-circle.yaml").read_text())
    data["plant"] = {**(data.get("plant") or {}), "encoder_counts": 2 ** 16,
                     "noise": {"tau": [0.5, 1.0, 0.3, 0.01, 0.01, 0.001]}, "seed": 4}
    sc = tmp_path / "noisy.yaml"
    sc.write_text(yaml.safe_dump(data, sort_keys=False))
    res = CliRunner().invoke(main, ["sil", "--robot", str(PUMA), "--scenario", str(sc),
                                    "--duration", "6", "--out", str(tmp_path / "r"), "-q"])
    assert res.exit_code == 0, res.output
    s = load_samples([tmp_path / "r"], pkg, cutoff=5.0, reference=True)
    assert np.max(np.abs(s.reference[0] - s.q)) < 1e-4
    for method in ("iv", "wls"):
        got = identify(pkg, s, method, tmp_path / "build")
        assert np.all(np.abs(got.values - pkg.a_d_values) < 4 * got.std), method


def test_codegen_writes_the_identified_spec_and_its_package_has_those_parameters(arm,
                                                                                  tmp_path):
    """codegen --identified: the spec with PC-WLS's link parameters (the payload folded
    into them), which codegen then derives again from scratch: the new package's base
    parameters are the identified ones (a second derivation, 1e-8). Its masses are a
    rigid body's near the spec's, not the solver's arbitrary choice where the data says
    nothing. Files of the wrong kind or spec, and outputs that exist, are refused."""
    pytest.importorskip("cvxpy", reason="cvxpy is not installed")
    import json

    import yaml

    from generator.cli import main as codegen

    pkg, m, build = arm
    t, q, qd, qdd = _motion(m, seed=4)
    src = _csv(tmp_path / "log.csv", t, q, m.inverse_dynamics(q, qd, qdd))
    r = CliRunner()
    ident = tmp_path / "id.yaml"
    res = r.invoke(main, ["identify", str(src), "--robot", str(PLANAR3), "--method",
                          "pc-wls", "--cutoff", "50", "--out", str(ident)])
    assert res.exit_code == 0, res.output
    spec = ROOT / "robots" / "planar3.yaml"
    new = tmp_path / "planar3-id.yaml"
    res = r.invoke(codegen, [str(spec), "--identified", str(ident), "--spec-out", str(new)])
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load(new.read_text())
    assert "payload" not in doc
    for link, true_mass in zip(doc["links"], (0.15, 0.10, 0.28 + 0.10), strict=True):
        assert 0.5 * true_mass < link["mass"] < 2 * true_mass, doc["links"]
    out = tmp_path / "pkg"
    res = r.invoke(codegen, [str(new), "--out", str(out)])
    assert res.exit_code == 0, res.output
    again = {e["name"]: e["value"] for e in json.loads((out / "manifest.json").read_text())["a_d"]}
    identified = yaml.safe_load(ident.read_text())["a_d"]
    for name, v in again.items():
        assert abs(v - identified[name]["value"]) <= 1e-8 * abs(identified[name]["value"]), \
            (name, v, identified[name])
    # refusals: an existing --spec-out, no --spec-out, a WLS file, another spec's file
    before = new.read_text()
    res = r.invoke(codegen, [str(spec), "--identified", str(ident), "--spec-out", str(new)])
    assert res.exit_code == 2 and new.read_text() == before
    res = r.invoke(codegen, [str(spec), "--identified", str(ident)])
    assert res.exit_code == 2 and "--spec-out" in res.output
    wls = tmp_path / "wls.yaml"
    assert r.invoke(main, ["identify", str(src), "--robot", str(PLANAR3), "--cutoff", "50",
                           "--out", str(wls)]).exit_code == 0
    res = r.invoke(codegen, [str(spec), "--identified", str(wls), "--spec-out",
                             str(tmp_path / "x.yaml")])
    assert res.exit_code == 2 and "pc-wls" in res.output, res.output
    res = r.invoke(codegen, [str(ROOT / "robots" / "scara4.yaml"), "--identified", str(ident),
                             "--spec-out", str(tmp_path / "y.yaml")])
    assert res.exit_code == 2 and "another spec" in res.output, res.output
    assert not (tmp_path / "x.yaml").exists() and not (tmp_path / "y.yaml").exists()
    # an edited negative mass (or friction) was made a massless link, silently
    assert "m_2" in yaml.safe_load(ident.read_text())["standard"]
    for key, value in (("m_2", -0.05), ("fv_1", -0.3)):
        data = yaml.safe_load(ident.read_text())
        if key not in data["standard"]:
            continue
        data["standard"][key] = value
        edited = tmp_path / f"edited-{key}.yaml"
        edited.write_text(yaml.safe_dump(data))
        res = r.invoke(codegen, [str(spec), "--identified", str(edited), "--spec-out",
                                 str(tmp_path / f"z-{key}.yaml")])
        assert res.exit_code == 2 and "negative" in res.output, res.output
        assert not (tmp_path / f"z-{key}.yaml").exists()


def test_a_console_that_goes_away_does_not_cost_the_file(arm, tmp_path):
    """`hil-run identify ... | head -c 0`: the pipe closes before the table is printed,
    and identified.yaml is written all the same (the files come before the console)."""
    import subprocess
    import sys

    pkg, m, build = arm
    t, q, qd, qdd = _motion(m)
    src = _csv(tmp_path / "log.csv", t, q, m.inverse_dynamics(q, qd, qdd))
    out = tmp_path / "id.yaml"
    cmd = (f"{sys.executable} -c 'from hil_runner.cli import main; main()' identify {src} "
           f"--robot {PLANAR3} --cutoff 50 --out {out} | head -c 0")
    subprocess.run(cmd, shell=True, cwd=ROOT, check=False, capture_output=True)
    assert "a_d:" in out.read_text()


def test_a_fit_that_cannot_be_trusted_is_said_to_be_one(arm, tmp_path):
    """A useless identification got no warning (p1 = 50.8 +- 27.6, true 0.04; 160 %
    validation error). A motion whose outer joints barely move leaves parameters loose
    and the fit poorly conditioned; a torque the model cannot explain shows in validation; both
    are said with what to do. A well-excited, noise-free fit draws no warning."""
    from hil_runner.identify.quality import warnings
    from hil_runner.identify.validate import predicted

    pkg, m, build = arm
    t, q, qd, qdd = _motion(m)
    good = identify(pkg, load_samples([_csv(tmp_path / "good.csv", t, q,
                                            m.inverse_dynamics(q, qd, qdd))], pkg,
                                      cutoff=50.0), "wls", build)
    assert warnings(pkg, good) == []
    # the outer joints barely move: a motion that hardly excites what they carry
    q1, qd1, qdd1 = (np.column_stack([a[:, 0], 0.01 * a[:, 1:]]) for a in (q, qd, qdd))
    tau = m.inverse_dynamics(q1, qd1, qdd1) + np.random.default_rng(1).normal(
        0, 1e-2, (len(t), m.n))
    one = identify(pkg, load_samples([_csv(tmp_path / "one.csv", t, q1, tau)], pkg,
                                     cutoff=50.0), "ols", build)
    said = " ".join(warnings(pkg, one))
    assert "does not pin them down" in said and "hil-run excite" in said, said
    other = _csv(tmp_path / "other.csv", t, q, 3.0 * m.inverse_dynamics(q, qd, qdd))
    check = predicted(pkg, load_samples([other], pkg, 50.0, 1), good)
    assert "the model does not describe these runs" in " ".join(warnings(pkg, good, check))
    bad = type(good)(**{**good.__dict__, "values": -np.abs(good.values)})
    assert "--method pc-wls" in " ".join(warnings(pkg, bad))

