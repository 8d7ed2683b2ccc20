"""identify on logs as real arms write them: jittered stamps, stale torque samples,
gaps, other column names and units, ROS bags and MCAP files; the cutoff chosen by the
data against the best one found in hindsight; deviations that hold when the model is
wrong. Truths: a known function sampled at known times, the synthetic log's exact
torque (tests/reallog.py), the same data written in other forms."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT
from reallog import motion, plain_csv, real_log, split, write_csv

from hil_runner.cli import main
from hil_runner.identify import identify, load_samples
from hil_runner.identify.load import validation_samples
from hil_runner.identify.logs import MIN_SEGMENT, STALE_RUN, regular, stale_mask
from hil_runner.identify.validate import predicted
from hil_runner.model import load_model
from hil_runner.package import RunnerError, load_package

PLANAR3 = ROOT / "generated" / "planar3"


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    build = tmp_path_factory.mktemp("build")
    return load_package(PLANAR3), load_model(PLANAR3, build)


@pytest.fixture(scope="module")
def log(arm):
    return real_log(arm[1], seconds=21.0, noise=0.02, seed=3)


def test_a_jittered_log_is_resampled_onto_its_nominal_grid():
    rng = np.random.default_rng(0)
    t = np.concatenate([[0.0], np.cumsum(1e-3 * rng.uniform(0.7, 1.3, 5000))])
    x = np.column_stack([np.sin(2 * np.pi * 0.5 * t), np.cos(2 * np.pi * 1.5 * t)])
    segs, rep = regular("log", t, {"q": x, "tau": x.copy()}, ())
    assert rep.resampled and len(segs) == 1 and not rep.gaps
    assert rep.rate_hz == pytest.approx(1000.0, rel=0.02)
    g = segs[0].t
    np.testing.assert_allclose(np.diff(g), 1.0 / rep.rate_hz, rtol=1e-9)
    truth = np.column_stack([np.sin(2 * np.pi * 0.5 * g), np.cos(2 * np.pi * 1.5 * g)])
    # linear interpolation of 1.5 Hz over 1.3 ms steps: under (w dt)^2 / 8
    assert np.max(np.abs(segs[0].cols["q"] - truth)) < (2 * np.pi * 1.5 * 1.3e-3) ** 2 / 8
    assert "resampled" in rep.sentence() and "jitter" in rep.sentence()


def test_an_even_log_is_left_as_it_is():
    t = np.arange(2000) * 2e-3
    x = np.random.default_rng(1).normal(size=(2000, 2))
    segs, rep = regular("log", t, {"q": x, "tau": x}, ())
    assert rep.clean and segs[0].t is t or np.array_equal(segs[0].t, t)
    assert np.array_equal(segs[0].cols["tau"], x)


def test_stale_samples_are_missing_and_held_values_are_kept():
    x = np.random.default_rng(2).normal(size=(400, 2))
    x[10, 0] = x[9, 0]  # one missed update
    x[20:23, 1] = x[19, 1]  # three in a row: still a stale sensor
    x[50:50 + STALE_RUN + 5, 0] = x[49, 0]  # a long hold: a value really held
    m = stale_mask(x)
    assert m[10, 0] and m[20:23, 1].all() and m.sum() == 4
    t = np.arange(400) * 1e-3
    truth = np.column_stack([np.sin(t * 7), np.cos(t * 5)])
    stale = truth.copy()
    stale[100, 0] = stale[99, 0]
    segs, rep = regular("log", t, {"q": truth, "tau": stale})
    assert rep.stale["tau"] == [1, 0] and rep.resampled
    fixed = segs[0].cols["tau"]
    # linear interpolation over the two steps around it: (w 2 dt)^2 / 8 of the signal
    assert abs(fixed[100, 0] - truth[100, 0]) < (7 * 2e-3) ** 2 / 8


def test_a_gap_splits_the_log_and_nothing_is_interpolated_across_it():
    t = np.concatenate([np.arange(3000) * 1e-3, 3.5 + np.arange(3000) * 1e-3,
                        7.0 + np.arange(MIN_SEGMENT - 10) * 1e-3])
    q = np.sin(2 * np.pi * 0.3 * t)[:, None]
    segs, rep = regular("log", t, {"q": q, "tau": q}, ())
    assert len(segs) == 2 and len(rep.gaps) == 2 and len(rep.dropped) == 1
    assert rep.gaps[0] == pytest.approx((2.999, 3.5))
    assert segs[0].t[-1] < 3.0 and segs[1].t[0] >= 3.5
    assert "segments filtered apart" in rep.sentence() and "left out" in rep.sentence()


def test_repeated_stamps_are_dropped_and_backwards_time_refused():
    t = np.arange(100) * 1e-3
    t2 = np.insert(t, 50, t[50])
    x = np.arange(101, dtype=float)[:, None]
    segs, rep = regular("log", t2, {"q": x, "tau": x}, ())
    assert rep.duplicates == 1 and len(segs[0].t) == 100
    back = t.copy()
    back[40], back[41] = back[41], back[40]
    with pytest.raises(RunnerError, match="does not increase at row 42"):
        regular("log", back, {"q": x[:100], "tau": x[:100]}, ())


def _single_best(errors: dict[float, np.ndarray]) -> np.ndarray:
    """The errors of the one fixed cutoff whose joints' mean error is the least."""
    return min(errors.values(), key=lambda e: float(np.mean(e)))


def test_the_default_cutoff_is_near_the_best_in_hindsight(arm, log, tmp_path):
    """The issue's measure: the held-out error (scored through one filter for all) of
    the default against every fixed cutoff of a grid; each joint within 1.1x of the
    best single cutoff's, and the old rule's cutoff (its cap, 0.1 fs, here) worse."""
    pkg, m = arm
    fit, held = split(log, 15.0)
    a, b = write_csv(tmp_path / "fit.csv", log, fit), write_csv(tmp_path / "held.csv", log, held)
    check = validation_samples([b], pkg)

    def error(cutoff):
        s = load_samples([a], pkg, cutoff)
        return predicted(pkg, check, identify(pkg, s, "wls")).relative, s

    default, s = error(None)
    assert "cross-validation" in s.choice.why and len(s.choice.table) >= 9
    fixed = {fc: error(fc)[0] for fc in (1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 100.0)}
    best = _single_best(fixed)
    assert np.all(default <= 1.1 * best), (default, best)
    assert np.mean(fixed[100.0]) > np.mean(default)


def test_bags_and_mcap_files_read_as_the_csv_does(arm, log, tmp_path):
    """A ROS 1 bag, a ROS 2 bag (SQLite) and a bare MCAP file written with rosbags here,
    their JointState messages naming the joints in another order beside a gripper the
    spec does not have: the same samples as the CSV of the same log."""
    pytest.importorskip("rosbags")
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    pkg, _ = arm
    rows = slice(0, 4000)
    csv = write_csv(tmp_path / "log.csv", log, rows)
    names = list(pkg.joint_names)
    order = [2, 0, 1]  # the bag's joints: link3, gripper, link1, link2

    def message(types, k):
        JS = types.types["sensor_msgs/msg/JointState"]
        Header = types.types["std_msgs/msg/Header"]
        Time = types.types["builtin_interfaces/msg/Time"]
        sec = int(log.t[k])
        stamp = Time(sec=sec, nanosec=int(round((log.t[k] - sec) * 1e9)))
        pick = lambda v: np.array([v[k, order[0]], 0.5, v[k, order[1]], v[k, order[2]]])  # noqa: E731
        ros1_header = "seq" in Header.__dataclass_fields__
        header = Header(seq=k, stamp=stamp, frame_id="") if ros1_header else \
            Header(stamp=stamp, frame_id="")
        return JS(header=header,
                  name=[names[order[0]], "gripper", names[order[1]], names[order[2]]],
                  position=pick(log.q), velocity=pick(log.q_dot), effort=pick(log.tau))

    ros1 = get_typestore(Stores.ROS1_NOETIC)
    with Writer1(tmp_path / "run.bag") as w:
        con = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ros1)
        for k in range(4000):
            w.write(con, int(log.t[k] * 1e9) + 1,
                    ros1.serialize_ros1(message(ros1, k), "sensor_msgs/msg/JointState"))
    ros2 = get_typestore(Stores.ROS2_HUMBLE)
    for plugin, folder in ((StoragePlugin.SQLITE3, "sql"), (StoragePlugin.MCAP, "mc")):
        with Writer2(tmp_path / folder, version=9, storage_plugin=plugin) as w:
            con = w.add_connection("/joint_states", "sensor_msgs/msg/JointState",
                                   typestore=ros2)
            for k in range(4000):
                w.write(con, int(log.t[k] * 1e9) + 1,
                        ros2.serialize_cdr(message(ros2, k), "sensor_msgs/msg/JointState"))
    bare = tmp_path / "bare.mcap"
    bare.write_bytes(next((tmp_path / "mc").glob("*.mcap")).read_bytes())
    want = load_samples([csv], pkg, 8.0)
    for src in (tmp_path / "run.bag", tmp_path / "sql", bare):
        got = load_samples([src], pkg, 8.0)
        # the bags' stamps are whole nanoseconds: the median step, and so the grid,
        # move by up to 1e-6 of a step (4 us over the 4 s)
        np.testing.assert_allclose(got.tau, want.tau, rtol=0, atol=1e-5)
        np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-5)
    # and through the command, with the topic named
    out = tmp_path / "id.yaml"
    res = CliRunner().invoke(main, ["identify", str(bare), "--topic", "/joint_states",
                                    "--robot", str(PLANAR3), "--cutoff", "8", "--out",
                                    str(out)])
    assert res.exit_code == 0, res.output
    assert "a_d:" in out.read_text()
    res = CliRunner().invoke(main, ["identify", str(bare), "--topic", "/nothing",
                                    "--robot", str(PLANAR3), "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "--topic /nothing is not in it" in res.output, res.output


def test_a_bag_without_the_spec_joints_names_what_it_has(arm, tmp_path):
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JS = ts.types["sensor_msgs/msg/JointState"]
    with Writer(tmp_path / "b", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        con = w.add_connection("/js", JS.__msgtype__, typestore=ts)
        for k in range(20):
            msg = JS(header=ts.types["std_msgs/msg/Header"](
                stamp=ts.types["builtin_interfaces/msg/Time"](sec=k, nanosec=0), frame_id=""),
                name=["elbow_joint"], position=np.zeros(1), velocity=np.zeros(1),
                effort=np.zeros(1))
            w.write(con, k, ts.serialize_cdr(msg, JS.__msgtype__))
    with pytest.raises(RunnerError, match="the bag's joints: elbow_joint"):
        load_samples([tmp_path / "b"], arm[0], 5.0)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
    with pytest.raises(RunnerError, match="not a readable ROS bag or MCAP file"):
        load_samples([junk], arm[0], 5.0)


def test_other_column_names_and_units_through_columns(arm, log, tmp_path):
    """--columns: a CSV with its own names, t in milliseconds and q in degrees, reads as
    the plain CSV of the same log."""
    pkg, _ = arm
    rows = slice(0, 5000)
    plain = write_csv(tmp_path / "plain.csv", log, rows)
    scaled = type(log)(log.t * 1e3, np.degrees(log.q), log.q_dot, log.tau, log.tau_true)
    other = write_csv(tmp_path / "other.csv", scaled, rows,
                      {"t": "stamp_ms", "q": "pos_", "q_dot": "vel_", "tau": "effort_"})
    out = tmp_path / "a.yaml"
    r = CliRunner()
    res = r.invoke(main, ["identify", str(other), "--robot", str(PLANAR3), "--cutoff", "8",
                          "--out", str(out), "--columns",
                          "t=stamp_ms*milli,q{i}=pos_{i}*deg", "--columns",
                          "q_dot{i}=vel_{i},tau{i}=effort_{i}"])
    assert res.exit_code == 0, res.output
    res = r.invoke(main, ["identify", str(plain), "--robot", str(PLANAR3), "--cutoff", "8",
                          "--out", str(tmp_path / "b.yaml")])
    assert res.exit_code == 0, res.output
    import yaml

    va = yaml.safe_load(out.read_text())["a_d"]
    vb = yaml.safe_load((tmp_path / "b.yaml").read_text())["a_d"]
    for k in va:
        assert va[k]["value"] == pytest.approx(vb[k]["value"], rel=1e-7, abs=1e-12)
    for bad, needle in (("q1", "OURS=THEIRS"), ("x9=a", "is none of"), ("q7=a", "is none of"),
                        ("t=a*furlong", "neither a number"), ("t=a*0", "other than 0"),
                        ("t=a*nan", "finite")):
        res = r.invoke(main, ["identify", str(other), "--robot", str(PLANAR3), "--out",
                              str(tmp_path / "c.yaml"), "--columns", bad])
        assert res.exit_code == 2 and needle in res.output, (bad, res.output)
        assert "Traceback" not in res.output
    res = r.invoke(main, ["identify", str(other), "--robot", str(PLANAR3), "--out",
                          str(tmp_path / "c.yaml"), "--columns", "t=nope"])
    assert res.exit_code == 2 and "missing columns nope" in res.output, res.output


def test_the_block_bootstrap_widens_where_the_model_is_wrong(arm, tmp_path):
    """With the sensor's noise alone the block bootstrap's deviations agree with the
    model-based ones; with a torque the model lacks (a smooth Coulomb friction of 0.3 N
    m: a misfit correlated over time), they come out wider, where the model-based ones
    do not move."""
    pkg, m = arm
    t = np.arange(0.0, 20.0, 2e-3)
    q, qd, qdd = motion(m.n, t, 4)
    tau = m.inverse_dynamics(q, qd, qdd)
    rng = np.random.default_rng(5)
    noisy = tau + rng.normal(0, 0.02 * np.sqrt(np.mean(tau ** 2, axis=0)), tau.shape)
    wrong = noisy + 0.3 * np.tanh(qd / 0.05)
    ratios = []
    for name, torque in (("clean", noisy), ("wrong", wrong)):
        path = plain_csv(tmp_path / f"{name}.csv", t, q, torque)
        r = identify(pkg, load_samples([path], pkg, 10.0), "wls")
        ratios.append(np.median(r.boot / r.std))
    assert 0.6 < ratios[0] < 1.6, ratios
    assert ratios[1] > 2.0 * ratios[0], ratios


def test_ols_deviations_hold_when_joints_are_unequally_noisy(arm, tmp_path):
    """OLS pooled one residual variance over all joints: with joint 3's torque noise 30
    times joint 1's, its reported deviations were 0.5-3x off per parameter. Each
    joint's own variance: within 30 % of the spread over 60 noise draws."""
    pkg, m = arm
    t = np.arange(0.0, 8.0, 2e-3)
    q, qd, qdd = motion(m.n, t, 6)
    tau = m.inverse_dynamics(q, qd, qdd)
    sigma = np.array([0.002, 0.01, 0.06])
    rng = np.random.default_rng(7)
    from hil_runner.identify.samples import Samples

    est, said = [], []
    for _ in range(60):
        s = Samples(t, q, qd, qdd, tau + rng.normal(0, sigma, tau.shape), ["draw"])
        r = identify(pkg, s, "ols")
        est.append(r.values)
        said.append(r.std)
    spread = np.std(est, axis=0, ddof=1)
    ratio = np.median(said, axis=0) / spread
    assert np.all((ratio > 0.7) & (ratio < 1.3)), ratio


def test_the_correlated_sandwich_by_fft_equals_the_lag_sum():
    """Z^T R Z with R the filter's Toeplitz correlation, by FFT, against the sum over
    lags written out (the way it was computed, too slowly for a whole 1 kHz log)."""
    from hil_runner.identify.solve import _toeplitz_form

    rng = np.random.default_rng(0)
    for count, n, p, lags in ((50, 3, 9, 1), (500, 3, 9, 7), (300, 6, 22, 120),
                              (40, 2, 4, 60)):
        Z = rng.normal(size=(count, n, p))
        rho = np.exp(-np.arange(lags) / 10.0)[:count]
        flat, want = Z.reshape(-1, p), np.zeros((p, p))
        for k in range(len(rho)):
            c = flat[:(count - k) * n].T @ flat[k * n:]
            want += rho[k] * (c if k == 0 else c + c.T)
        np.testing.assert_allclose(_toeplitz_form(Z, rho), want, rtol=1e-12,
                                   atol=1e-12 * np.abs(want).max())


def test_a_commanded_torque_held_over_its_period_is_read_as_a_runs(tmp_path):
    """--torque held: a CSV of a run's own commanded torque (held over each period)
    identifies as the run folder does, which fits the held torque's mean; read as a
    sensor's reading it lags half a period and lands elsewhere."""
    from conftest import ROOT as root

    pkg = load_package(PLANAR3)
    run = tmp_path / "run"
    res = CliRunner().invoke(main, ["sil", "--robot", str(PLANAR3), "--scenario",
                                    str(root / "scenarios" / "planar3-excite.yaml"), "-q",
                                    "--figures", "none", "--out", str(run)])
    assert res.exit_code == 0, res.output
    log = np.load(run / "log.npz")
    csv = tmp_path / "commanded.csv"
    csv.write_text("t,q1,q2,q3,q_dot1,q_dot2,q_dot3,tau1,tau2,tau3\n" + "\n".join(
        ",".join(repr(float(v)) for v in r)
        for r in np.column_stack([log["t"], log["q"], log["q_dot"], log["tau"]])) + "\n")
    folder = identify(pkg, load_samples([run], pkg, 5.0), "wls").values
    held = identify(pkg, load_samples([csv], pkg, 5.0, held=True), "wls").values
    raw = identify(pkg, load_samples([csv], pkg, 5.0), "wls").values
    np.testing.assert_allclose(held, folder, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(raw - folder) / np.abs(folder)) > 1e-3


def test_a_noise_free_runs_deviations_are_said_to_be_no_confidence(arm, log, tmp_path):
    """On runs without sensor models every residual is the model's misfit: the std
    column is no confidence interval there (p1 9.7 of its std off on the quick start's
    run), and the warnings say so; a file's fit is not told that."""
    from hil_runner.identify.quality import warnings

    pkg, _ = arm
    r = identify(pkg, load_samples([write_csv(tmp_path / "a.csv", log)], pkg, 8.0), "wls")
    assert any("no sensor models" in w for w in warnings(pkg, r, reads=["simulated"]))
    assert not any("no sensor models" in w for w in warnings(pkg, r, reads=["file"]))
    assert not any("no sensor models" in w
                   for w in warnings(pkg, r, reads=["simulated", "sensed"]))
