"""hil-run sweep: the plan is reproducible and stays in its ranges, a sweep row is the
run of a scenario file written with the same values (an independent path through the
scenario reader), the table is the same in one process, two processes and on a Dask
LocalCluster, hostile --vary/--scheduler text is refused, and an interrupted sweep
writes the runs that finished."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_runner.api import simulate
from hil_runner.cli import main
from hil_runner.package import RunnerError, load_package
from hil_runner.sweep import execute as sw
from hil_runner.sweep import plan as pl

PLANAR3 = ROOT / "generated" / "planar3"
SMALL = ["--vary", "payload=0:0.3", "--vary", "alpha=2:20:log", "--samples", "5",
         "--duration", "2", "--seed", "7", "-q"]


def test_the_plan_is_reproducible_and_stays_in_its_ranges():
    varies = [pl.parse_vary("payload=0.05:0.3"), pl.parse_vary("alpha=1:30:log"),
              pl.parse_vary("K_scale=0.5,1,2")]
    a = pl.plan(varies, "mc", 400, 5, 11, ["rv", "rvs"])
    assert a == pl.plan(varies, "mc", 400, 5, 11, ["rv", "rvs"])
    assert a != pl.plan(varies, "mc", 400, 5, 12, ["rv", "rvs"])
    pay = np.array([v["payload"] for _, v, _ in a])
    alpha = np.array([v["alpha"] for _, v, _ in a])
    assert pay.min() >= 0.05 and pay.max() <= 0.3
    assert alpha.min() >= 1 and alpha.max() <= 30
    # log-uniform: about half the draws below the geometric mean sqrt(30)
    assert 0.4 < np.mean(alpha < math.sqrt(30)) < 0.6
    assert {v["K_scale"] for _, v, _ in a} == {0.5, 1.0, 2.0}
    assert len({s for _, _, s in a}) == 400  # a noise seed per sample

    grid = pl.plan([pl.parse_vary("alpha=1:9"), pl.parse_vary("K_scale=0.5,2")], "grid", 0,
                   5, 0, ["rv"])
    assert len(grid) == 10
    assert sorted({v["alpha"] for _, v, _ in grid}) == [1.0, 3.0, 5.0, 7.0, 9.0]
    with pytest.raises(RunnerError, match="more than once"):
        pl.plan([pl.parse_vary("alpha=1:2"), pl.parse_vary("alpha=3:4")], "mc", 2, 2, 0,
                ["rv"])


BAD_VARY = ["alpha", "alpha=", "=1:2", "foo=1:2", "alpha=2:1", "alpha=0:1", "alpha=1:nan",
            "alpha=1:inf", "alpha=1:2:lin", "alpha=1:2:3:4", "alpha=-1:1:log", "payload=-1:1",
            "alpha=1e999", "alpha=1,,2", "alpha=0x10", "alpha=1_0", "alpha=\u0661",
            "noise_q=-0.1", "alpha=" + ",".join(["1"] * 1001), "alpha=1:2\n", "a\x00=1"]


@pytest.mark.parametrize("text", BAD_VARY, ids=range(len(BAD_VARY)))
def test_bad_vary_is_refused_with_what_to_write(text):
    with pytest.raises(RunnerError, match="--vary"):
        pl.parse_vary(text)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=40))
def test_any_vary_text_parses_or_is_refused(text):
    try:
        v = pl.parse_vary(text)
    except RunnerError:
        return
    assert v.key in pl.KEYS
    assert all(math.isfinite(x) for x in (v.values or (v.lo, v.hi)))


@pytest.mark.parametrize("address", ["garbage!!", "tcp://h:99999", "", "tcp://h:1/x",
                                     "tcp://h", "h:1\n"])
def test_bad_scheduler_addresses_are_refused(address):
    with pytest.raises(RunnerError, match="--scheduler"):
        sw.check_scheduler(address)


def test_a_sweep_row_is_the_run_of_a_scenario_written_with_its_values(tmp_path):
    """The sweep's own edit of the scenario (sweep.apply) against the scenario reader fed
    a file with the same values: payload, both alphas, the a_d estimate and K (x2, exact
    in binary), bit for bit."""
    text = (ROOT / "scenarios" / "paper.yaml").read_text()
    K_rows = re.search(r"  K: (\[\[.*?\]\])", text, re.S).group(1)
    K = np.array(json.loads(K_rows.replace("\n", " ")))
    edited = text.replace(K_rows, json.dumps((2 * K).tolist()))
    edited = edited.replace("alpha: 10,", "alpha: 5.0,").replace("alpha: 1.5,", "alpha: 5.0,")
    edited = edited.replace("a_d: {scale: 0.8}", "a_d: {scale: 0.9}")
    edited += "\nplant:\n  payload: 0.2\n"
    path = tmp_path / "edited.yaml"
    path.write_text(edited)
    values = (("payload", 0.2), ("alpha", 5.0), ("a_d_scale", 0.9), ("K_scale", 2.0))
    for law in ("rv", "rvs"):
        direct = simulate(PLANAR3, path, law, duration=3.0, build_dir=tmp_path)
        job = sw.Job(sample=0, controller=law, values=values, seed=0, robot=str(PLANAR3),
                     scenario=str(ROOT / "scenarios" / "paper.yaml"), precision="double",
                     duration=3.0, tolerance=1e-3, build_dir=str(tmp_path))
        row = sw.run_one(job)
        s = direct.summary
        assert row["final_position_error"] == s["final_position_error"]
        assert row["mean_position_error"] == s["mean_position_error"]
        assert row["diverged"] == s["diverged"]["diverged"]
        assert row["max_torque"] == max(s["max_torque"])
        err = np.linalg.norm(direct.arrays["x"][:, :2] - direct.arrays["x_d"][:, :2], axis=1)
        assert row["max_position_error"] == err.max()
        assert row["loop"] == "c"


def _table(folder):
    with open(folder / "runs.csv") as f:
        return list(csv.DictReader(f))


def test_the_same_seed_gives_the_same_table_everywhere(tmp_path):
    """One process, two processes and a Dask LocalCluster (two worker processes); the
    runs a Dask worker keeps (--keep-runs) are those the calling process keeps."""
    distributed = pytest.importorskip("distributed", reason="needs manipgen[sweep]")
    runner = CliRunner()
    outs = {}
    for name, extra in (("one", ["--workers", "1", "--keep-runs"]),
                        ("two", ["--workers", "2"])):
        outs[name] = tmp_path / name
        r = runner.invoke(main, ["sweep", "--robot", str(PLANAR3), *SMALL, *extra,
                                 "--out", str(outs[name])])
        assert r.exit_code == 0, r.output
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        outs["dask"] = tmp_path / "dask"
        r = runner.invoke(main, ["sweep", "--robot", str(PLANAR3), *SMALL, "--scheduler",
                                 cluster.scheduler_address, "--keep-runs",
                                 "--out", str(outs["dask"])])
        assert r.exit_code == 0, r.output
    kept = sorted(p.name for p in (outs["one"] / "runs").iterdir())
    assert len(kept) == 10 and kept == sorted(p.name for p in (outs["dask"] / "runs").iterdir())
    for name in kept:
        with np.load(outs["one"] / "runs" / name / "log.npz") as a, \
                np.load(outs["dask"] / "runs" / name / "log.npz") as b:
            assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)
    first = (outs["one"] / "runs.csv").read_bytes()
    assert (outs["two"] / "runs.csv").read_bytes() == first
    assert (outs["dask"] / "runs.csv").read_bytes() == first
    rows = _table(outs["one"])
    assert len(rows) == 10 and [r["controller"] for r in rows[:2]] == ["rv", "rvs"]
    assert rows[0]["payload"] == rows[1]["payload"]  # RV and RVS see the same sample
    meta = json.loads((outs["dask"] / "sweep.json").read_text())
    assert meta["completed"] == meta["planned"] == 10 and not meta["interrupted"]
    assert {"convergence.png", "errors.png", "stability.png"} <= set(meta["figures"])
    assert sum(s["runs"] for s in meta["rates"].values()) == 10
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(outs["one"] / "runs.parquet").to_pylist()
    for a, b in zip(table, rows, strict=True):
        assert a["final_position_error"] == float(b["final_position_error"])
        assert a["status"] == b["status"]


def test_noise_runs_take_the_python_loop_and_their_seed(tmp_path):
    runner = CliRunner()
    out = tmp_path / "noise"
    r = runner.invoke(main, ["sweep", "--robot", str(PLANAR3), "--controller", "rv",
                             "--vary", "noise_x=1e-5,1e-4", "--samples", "3", "--duration", "1",
                             "--workers", "1", "-q", "--out", str(out)])
    assert r.exit_code == 0, r.output
    rows = _table(out)
    assert {r["loop"] for r in rows} == {"python"}
    # the same value with another noise seed gives another run
    pkg = load_package(PLANAR3)
    job = sw.Job(sample=0, controller="rv", values=(("noise_x", 1e-4),), seed=1,
                 robot=str(PLANAR3), scenario=str(ROOT / "scenarios" / "paper.yaml"),
                 precision="double", duration=1.0, tolerance=1e-3, build_dir=str(tmp_path))
    a = sw.run_one(job)
    b = sw.run_one(sw.Job(**{**job.__dict__, "seed": 2}))
    assert a["final_position_error"] != b["final_position_error"]
    assert sw.run_one(job)["final_position_error"] == a["final_position_error"]
    assert pkg.name == "planar3"


def _ctrl_c_after(monkeypatch, runs: int) -> list:
    """Ctrl-C once ``runs`` runs have finished; the jobs that did."""
    real = sw.run_one
    done = []

    def flaky(job):
        if len(done) == runs:
            raise KeyboardInterrupt
        done.append(job)
        return real(job)

    monkeypatch.setattr(sw, "run_one", flaky)
    return done


def test_an_interrupted_sweep_writes_the_runs_that_finished(tmp_path, monkeypatch):
    _ctrl_c_after(monkeypatch, 3)
    out = tmp_path / "cut"
    r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), *SMALL, "--workers", "1",
                                  "--out", str(out)])
    assert r.exit_code == 130, r.output
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["completed"] == 3 and meta["planned"] == 10
    assert "SIGINT" in meta["interrupted"]
    assert len(_table(out)) == 3
    assert "INTERRUPTED" in (out / "tables.md").read_text()


def test_a_sweep_never_replaces_what_is_not_its_own(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), *SMALL, "--workers", "1",
                                  "--out", str(mine), "--force"])
    assert r.exit_code == 2 and (mine / "notes.txt").read_text() == "keep me"
    out = tmp_path / "sweep"
    args = ["sweep", "--robot", str(PLANAR3), *SMALL, "--workers", "1", "--out", str(out)]
    assert CliRunner().invoke(main, args).exit_code == 0
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2 and "--force" in r.output
    assert CliRunner().invoke(main, [*args, "--force"]).exit_code == 0


@pytest.mark.parametrize("args,needle", [
    (["--controller", "rv,xx"], "--controller"),
    (["--vary", "payload=0:1", "--robot", str(ROOT / "generated" / "puma560"), "--scenario",
      "puma560-circle"], "payload"),
    (["--vary", "W_scale=1:2", "--controller", "rv"], "W_scale"),
    (["--scheduler", "nowhere"], "--scheduler"),
])
def test_bad_options_exit_2_with_a_reason(args, needle, tmp_path):
    r = CliRunner().invoke(main, ["sweep", "--samples", "2", "-q", "--out",
                                  str(tmp_path / "x"), *args])
    assert r.exit_code == 2 and needle in r.output, r.output
    assert not (tmp_path / "x").exists()


def _server(reply: bytes):
    """A TCP server on localhost that answers every connection with ``reply`` (nothing:
    it reads and stays silent), for 30 s at most; its address."""
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    srv.settimeout(30)

    def serve():
        try:
            while True:
                conn, _ = srv.accept()
                conn.settimeout(15)
                try:
                    conn.recv(4096)
                    if reply:
                        conn.sendall(reply)
                    conn.recv(4096)
                except OSError:
                    pass
                finally:
                    conn.close()
        except OSError:
            pass

    threading.Thread(target=serve, daemon=True).start()
    return f"tcp://127.0.0.1:{srv.getsockname()[1]}", srv


@pytest.mark.parametrize("reply,expected", [
    (b"HTTP/1.0 200 OK\r\nContent-Length: 5\r\n\r\nhello", "not a Dask scheduler"),
    (bytes(range(256)) * 8, "not a Dask scheduler"),
    (b"", "not a Dask scheduler?"),
])
def test_a_scheduler_address_that_is_no_dask_scheduler_is_refused(tmp_path, monkeypatch, reply,
                                                                  expected):
    """An HTTP server, one sending random bytes, one that never answers: exit 2 within
    the handshake's timeout (2 s here, 10 s in use), naming the problem, nothing written."""
    pytest.importorskip("distributed")
    monkeypatch.setattr(sw, "HANDSHAKE_TIMEOUT", 2.0)
    address, srv = _server(reply)
    try:
        r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), "--controller", "rv",
                                      "--samples", "2", "--duration", "0.2", "--scheduler",
                                      address, "--out", str(tmp_path / "s"), "-q"])
    finally:
        srv.close()
    assert r.exit_code == 2 and expected in r.output, r.output
    assert not (tmp_path / "s").exists()


def test_fail_on_diverge_exits_3_after_writing_the_sweep(tmp_path):
    """--fail-on-diverge: exit 3 when any run diverged (RVS at alpha = 40 1/s on the
    paper's arm diverges; at 1.5, the paper's, it does not), with every file written;
    0 without the flag."""
    args = ["sweep", "--robot", str(PLANAR3), "--controller", "rvs", "--vary",
            "alpha=1.5,40", "--mode", "grid", "--duration", "2", "-q", "--workers", "1"]
    plain = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "a")])
    assert plain.exit_code == 0, plain.output
    with open(tmp_path / "a" / "runs.csv") as f:
        status = {float(r["alpha"]): r["status"] for r in csv.DictReader(f)}
    assert status[40.0] == "diverged" and status[1.5] != "diverged"
    gate = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "b"),
                                     "--fail-on-diverge"])
    assert gate.exit_code == 3, gate.output
    assert "diverged (--fail-on-diverge)" in gate.output
    assert (tmp_path / "b" / "sweep.json").is_file()


def test_wilson_interval_against_its_closed_forms():
    """At k = 0 the upper bound is z^2 / (n + z^2), at k = n the lower bound is
    n / (n + z^2) (Wilson's interval at the ends); in between, it holds the rate."""
    from hil_runner.sweep.report import wilson

    z = 1.96
    for n in (1, 4, 30):
        p, lo, hi = wilson(0, n)
        assert p == 0 and lo == 0 and abs(hi - z * z / (n + z * z)) < 1e-12
        p, lo, hi = wilson(n, n)
        assert p == 1 and hi == 1 and abs(lo - n / (n + z * z)) < 1e-12
    p, lo, hi = wilson(7, 10)
    assert lo < p < hi and abs(p - 0.7) < 1e-15
    assert all(np.isnan(wilson(0, 0)))


def test_wilson_interval_holds_the_rate_at_every_count():
    """The bounds never cross the rate (6/6, 21/21, 0/11 put one 1e-16 past it before,
    a negative error bar matplotlib refuses)."""
    from hil_runner.sweep.report import wilson

    for n in range(1, 400):
        for k in range(n + 1):
            p, lo, hi = wilson(k, n)
            assert 0.0 <= lo <= p <= hi <= 1.0, (k, n, lo, p, hi)
            assert 100 * p - 100 * lo >= 0 and 100 * hi - 100 * p >= 0


def _failing_figures(monkeypatch):
    from hil_runner.sweep import report

    def broken(rows, varies, controllers, out, tolerance=None):
        (out / "convergence.png").write_bytes(b"half a png")  # a figure cut short
        raise ValueError("'yerr' must not contain negative values")

    monkeypatch.setattr(report, "figures", broken)


def test_a_figure_that_fails_loses_no_run(tmp_path, monkeypatch):
    """Every finished run is written (runs.csv, sweep.json with the error, tables.md and
    the kept run folders), the failure is a warning, the half-drawn figure is gone."""
    _failing_figures(monkeypatch)
    out = tmp_path / "sweep"
    r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), *SMALL, "--workers", "1",
                                  "--keep-runs", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "warning: the figures could not be drawn" in r.output
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["completed"] == 10 and meta["figures"] == []
    assert "negative values" in meta["figure_error"]
    assert len(_table(out)) == 10 and (out / "tables.md").is_file()
    assert len(list((out / "runs").iterdir())) == 10
    assert not list(out.glob("*.png"))


def test_figures_none_draws_nothing(tmp_path, monkeypatch):
    _failing_figures(monkeypatch)  # would fail if called
    out = tmp_path / "sweep"
    r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), *SMALL, "--workers", "1",
                                  "--figures", "none", "--out", str(out)])
    assert r.exit_code == 0 and "warning" not in r.output, r.output
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["figures"] == [] and "figure_error" not in meta and len(_table(out)) == 10


def test_all_or_none_converged_bins_draw(tmp_path):
    """The issue's own case: one key of six values, every bin all or none converged."""
    out = tmp_path / "sweep"
    r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), "--vary", "alpha=10",
                                  "--samples", "6", "--duration", "1", "-q", "--workers",
                                  "1", "--out", str(out)])
    assert r.exit_code == 0 and "warning" not in r.output, r.output
    assert "convergence.png" in json.loads((out / "sweep.json").read_text())["figures"]


def _noisy_excitation(tmp_path) -> str:
    """planar3-excite with a 2^16-count encoder and a torque sensor's noise."""
    path = tmp_path / "exc-noisy.yaml"
    path.write_text((ROOT / "scenarios" / "planar3-excite.yaml").read_text()
                    + "plant:\n  encoder_counts: 65536\n  noise: {tau: [0.02, 0.01, 0.005]}\n")
    return str(path)


def test_kept_runs_are_run_folders_that_identify_reads_sensed(tmp_path):
    """--keep-runs: each run's folder under runs/, its sensors' q and tau logged beside
    the truth (q on the encoder's grid, tau off by the torque sensor's noise), and
    identify fits what the sensors read; the runs' noise seeds differ, so their
    estimates do, each close to the truth; nothing hidden is left beside --out."""
    from hil_runner.identify import identify, load_samples

    out = tmp_path / "mc"
    r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), "--scenario",
                                  _noisy_excitation(tmp_path), "--controller", "rv",
                                  "--samples", "2", "--duration", "12", "--keep-runs",
                                  "--workers", "1", "-q", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "runs/" in r.output
    rows = _table(out)
    pkg = load_package(PLANAR3)
    truth = pkg.a_d_values
    estimates = []
    for row in rows:
        run_dir = out / "runs" / f"{int(row['sample']):05d}-rv"
        summary = json.loads((run_dir / "summary.json").read_text())
        assert summary["sweep"]["seed"] == int(row["seed"])
        with np.load(run_dir / "log.npz") as log:
            quantum = 2 * np.pi / 65536
            steps = log["q_sensed"] / quantum
            assert np.max(np.abs(steps - np.round(steps))) < 1e-6
            assert 0 < np.max(np.abs(log["q_sensed"] - log["q"])) <= quantum / 2 + 1e-12
            spread = np.std(log["tau_sensed"] - log["tau"], axis=0)
            np.testing.assert_allclose(spread, [0.02, 0.01, 0.005], rtol=0.1)
        s = load_samples([run_dir], pkg)
        assert [read for *_, read in s.filtering] == ["sensed"]
        got = identify(pkg, s, "wls", tmp_path / "build")
        assert np.all(np.abs(got.values - truth) < 6 * got.std + 1e-3 * np.abs(truth)), \
            (got.values - truth) / got.std
        estimates.append(got.values)
    assert not np.array_equal(*estimates)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_an_interrupted_sweep_keeps_the_runs_that_finished(tmp_path, monkeypatch):
    done = _ctrl_c_after(monkeypatch, 3)
    out = tmp_path / "cut"
    r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), *SMALL, "--workers", "1",
                                  "--keep-runs", "--out", str(out)])
    assert r.exit_code == 130, r.output
    kept = sorted(p.name for p in (out / "runs").iterdir())
    assert kept == [sw.run_name(j) for j in done]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_run_cut_while_kept_leaves_no_half_folder(tmp_path, monkeypatch):
    """Ctrl-C while a run's folder is being written (its hidden temp folder made, not yet
    renamed): the sweep keeps the whole runs and nothing half written."""
    real, calls = sw.keep_run, []

    def cut(folder, summary, arrays, row):
        calls.append(folder)
        if len(calls) == 3:
            folder.with_name(f".{folder.name}.tmp-1").mkdir()
            raise KeyboardInterrupt
        real(folder, summary, arrays, row)

    monkeypatch.setattr(sw, "keep_run", cut)
    out = tmp_path / "cut"
    r = CliRunner().invoke(main, ["sweep", "--robot", str(PLANAR3), *SMALL, "--workers", "1",
                                  "--keep-runs", "--out", str(out)])
    assert r.exit_code == 130, r.output
    assert sorted(p.name for p in (out / "runs").iterdir()) == [f.name for f in calls[:2]]


def test_a_run_with_sensors_writes_their_readings_to_log_mat(tmp_path):
    scipy_io = pytest.importorskip("scipy.io")
    out = tmp_path / "run"
    r = CliRunner().invoke(main, ["sil", "--robot", str(PLANAR3), "--scenario",
                                  _noisy_excitation(tmp_path), "--duration", "1", "-q",
                                  "--figures", "none", "--out", str(out)])
    assert r.exit_code == 0, r.output
    mat = scipy_io.loadmat(out / "log.mat", squeeze_me=True, struct_as_record=False)
    with np.load(out / "log.npz") as log:
        for name in ("q_sensed", "q_dot_sensed", "tau_sensed"):
            np.testing.assert_array_equal(mat[name].data, log[name])
    assert "torque sensor" in mat["tau_sensed"].name


def test_a_dead_worker_pool_is_explained():
    from concurrent.futures.process import BrokenProcessPool

    from hil_runner.cli.sweep import stopped_by

    why = stopped_by(BrokenProcessPool("A process in the process pool was terminated"))
    assert why.startswith("stopped by BrokenProcessPool") and "__main__" in why
    assert stopped_by(OSError("gone")) == "stopped by OSError: gone"
