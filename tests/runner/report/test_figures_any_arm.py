"""The figures hold for any arm, not only the paper's: fig4 plots the trajectory's own
plane (read back from the figure's lines), a spatial arm gets a 3-D path, a pose task an
orientation-error panel; fig6 draws the torque limits; fig7 has a small panel per
parameter when there are many, the worst named."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

from hil_runner.api import simulate
from hil_runner.report import figures


@pytest.fixture(scope="module")
def puma(tmp_path_factory):
    return simulate(ROOT / "generated" / "puma560", "puma560-circle", "rv", duration=0.6,
                    build_dir=tmp_path_factory.mktemp("build"))


def _drawn(monkeypatch, runs, tmp_path) -> dict:
    """Each figure by file name, as drawn (captured before it is saved)."""
    got = {}
    real = figures._Runs.save

    def keep(self, fig, name, **kw):
        got[name] = fig
        real(self, fig, name, **kw)

    monkeypatch.setattr(figures._Runs, "save", keep)
    figures.figures(runs, tmp_path)
    return got


def test_fig4_follows_trajectory_axes(puma, monkeypatch, tmp_path):
    s, a = puma.summary, puma.arrays
    assert s["trajectory_axes"] == [1, 2]  # puma560-circle: axes [y, z]
    fig = _drawn(monkeypatch, [(s, a)], tmp_path)["fig4_tracking.png"]
    plane = fig.axes[0]
    xd, yd = plane.lines[0].get_data()
    np.testing.assert_array_equal(xd, a["x_d"][:, 1])
    np.testing.assert_array_equal(yd, a["x_d"][:, 2])
    xs, ys = plane.lines[1].get_data()
    np.testing.assert_array_equal(xs, a["x"][:, 1])
    assert plane.get_xlabel() == "y (m)" and plane.get_ylabel() == "z (m)"
    # the circle moves in both plotted coordinates; x, the held one, would be a line
    assert np.ptp(xd) > 1e-3 and np.ptp(yd) > 1e-3 and np.ptp(a["x_d"][:, 0]) < 1e-12
    assert any(ax.name == "3d" for ax in fig.axes)


def test_fig6_draws_the_limits_and_fig7_a_panel_per_parameter(puma, monkeypatch, tmp_path):
    s, a = puma.summary, puma.arrays
    drawn = _drawn(monkeypatch, [(s, a)], tmp_path)
    p, nk = len(s["truth"]["a_d"]), len(s["truth"]["a_k"])
    panels = [ax for ax in drawn["fig7_estimates.png"].axes if ax.get_visible()]
    # past MAX_PANELS, the estimates that moved most over the run (a 59-parameter arm's
    # 61 panels were unreadable), each titled with its kind and formula
    assert p + nk > figures.MAX_PANELS and len(panels) == figures.MAX_PANELS
    red = [ax for ax in panels if ax.title.get_color() == "C3"]
    assert 1 <= len(red) <= figures.WORST
    names = list(s["truth"]["a_d_names"]) + list(s["truth"]["a_k_names"])
    truth = np.concatenate([s["truth"]["a_d"], s["truth"]["a_k"]])
    est = np.hstack([a["a_d_hat"], a["a_k_hat"]]) / np.where(truth == 0, 1, truth)
    moved = np.max(np.abs(est - est[0]), axis=0)
    want = {names[k] for k in np.argsort(-moved, kind="stable")[:figures.MAX_PANELS]}
    assert {ax.get_title().split(" ")[0] for ax in panels} == want
    kinds = dict(zip(s["truth"]["a_d_names"], s["truth"]["a_d_kinds"], strict=True))
    assert all(f"({kinds.get(ax.get_title().split(' ')[0], 'length')})" in ax.get_title()
               for ax in panels)
    tau_axes = drawn["fig6_torques.png"].axes
    limits = s["torque_limits"]
    for k, axi in enumerate(tau_axes):
        dashed = [ln for ln in axi.lines if ln.get_linestyle() == "--"]
        lo, hi = axi.get_ylim()
        if hi > 0.5 * limits[k] or lo < -0.5 * limits[k]:
            assert sorted(float(ln.get_ydata()[0]) for ln in dashed) == [-limits[k],
                                                                         limits[k]]


def test_a_pose_task_gets_an_orientation_panel(puma, monkeypatch, tmp_path):
    """A pose summary (made from the PUMA run's numbers: the figure code reads only
    the task words and arrays) draws |log(R R_d^T)| over time, its exact zero at the
    start left out of the log axis; the 3-D path on equal axes; fig5's rows named as
    the components of log(R R_d^T)."""
    s, a = dict(puma.summary), dict(puma.arrays)
    s["task"] = ["x", "y", "z", "rx", "ry", "rz"]
    rng = np.random.default_rng(0)
    for key in ("x", "x_d"):
        a[key] = np.hstack([a[key], rng.normal(0, 1e-3, (len(a["t"]), 3))])
    a["x"][0, 3:] = a["x_d"][0, 3:]  # a start on the orientation held: an exact zero
    drawn = _drawn(monkeypatch, [(s, a)], tmp_path)
    fig = drawn["fig4_tracking.png"]
    assert fig.axes[-1].get_ylabel() == "|log(R R_d^T)| (rad)"
    t, err = fig.axes[-1].lines[0].get_data()
    want = np.linalg.norm(a["x"][:, 3:] - a["x_d"][:, 3:], axis=1)
    assert np.isnan(err[0])  # left out, not drawn at 1e-12 (which set the axis' bottom)
    np.testing.assert_allclose(err[1:], want[1:])
    # the 3-D panel has one scale on its three axes
    ax3 = fig.axes[1]
    spans = [np.diff(lim)[0] for lim in (ax3.get_xlim(), ax3.get_ylim(), ax3.get_zlim())]
    np.testing.assert_allclose(spans, spans[0], rtol=1e-9)
    # fig5's orientation rows are log(R R_d^T)'s components
    labels = [ax.get_ylabel() for ax in drawn["fig5_task_errors.png"].axes]
    assert labels[3:] == [f"log(R R_d^T)_{c} (rad)" for c in "xyz"], labels
    assert labels[0] == "x - x_d (m)", labels


def test_compare_labels_carry_mode_and_precision():
    from hil_runner.report.tables import short

    a = {"controller": "rv", "scenario": "paper", "mode": "sil", "precision": "double"}
    b = {**a, "mode": "pil", "precision": "float"}
    assert short(a) != short(b) and "PIL float" in short(b)


def test_tables_of_another_arm_have_no_paper_framing(puma):
    """A 0.6 s PUMA run: no "Table 1/2/3" and no "ours:" (the paper's numbering and
    framing, beside its printed values), and the RMS window is the run's own second
    half, not 5-10 s."""
    from hil_runner.report.tables import tables

    s = puma.summary
    assert s["rms_position_error_window"]["from"] == pytest.approx(0.3)
    assert s["rms_position_error_window"]["to"] == pytest.approx(0.6)
    text = tables([s])
    assert "Table 1" not in text and "Table 3" not in text and "5-10 s" not in text
    assert "ours:" not in text  # "ours" only beside the paper's printed numbers
    assert "RMS pos err 0.3-0.6 s (m)" in text


def test_compare_of_another_arm_writes_no_empty_claims(puma, tmp_path):
    from click.testing import CliRunner

    from hil_runner.cli import main

    res = CliRunner().invoke(main, ["sil", "--robot", str(ROOT / "generated" / "puma560"),
                                    "--scenario", "puma560-circle", "--duration", "0.3",
                                    "--figures", "none", "-q", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert not list((tmp_path / "r").glob("*.png"))  # --figures none
    assert "fig4" not in res.output
    res = CliRunner().invoke(main, ["compare", str(tmp_path / "r"), "--out",
                                    str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "c" / "claims.md").exists()
    assert "no claims.md" in res.output
