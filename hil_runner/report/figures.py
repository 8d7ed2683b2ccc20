"""Figures (PNG) of one run or of several side by side: the analogues of the paper's
Figures 4-7, one function per figure. One run is a comparison of one, so ``hil-run
sil`` and ``hil-run compare`` draw with the same code.

Figure objects without pyplot: no global backend is chosen or changed, so this runs the
same on a headless machine and inside a user's notebook session.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contract.task import unit

from .tables import short

MAX_POINTS = 5000


def _thin(arrays: dict) -> dict:
    stride = max(1, len(arrays["t"]) // MAX_POINTS)
    return {k: v[::stride] for k, v in arrays.items()} if stride > 1 else arrays


def _fit(axi, values: list[np.ndarray]) -> None:
    data = np.concatenate([v[np.isfinite(v)] for v in values]) if values else []
    if len(data):
        lo, hi = float(np.min(data)), float(np.max(data))
        pad = 0.05 * (hi - lo) if hi > lo else max(1e-12, 0.05 * abs(hi) or 1e-6)
        axi.set_ylim(lo - pad, hi + pad)


class _Runs:
    """The runs of one set of figures, and what every figure shares: a diverged run
    beside converged ones must not set the scale, so the axes fit the converged runs
    (``scaled``), the diverged one is drawn as far as it stays inside, and a cross marks
    where it diverged (its label says when)."""

    def __init__(self, runs: list[tuple[dict, dict]], out: Path):
        # a figure of a long run draws at most ~MAX_POINTS points per line
        self.runs = [(s, _thin(a)) for s, a in runs]
        self.out, self.names = out, []
        self.task = runs[0][0]["task"]
        self.units = [unit(t) for t in self.task]
        self.diverged = [bool(s["diverged"]["diverged"]) for s, _ in self.runs]
        d = self.diverged
        self.scaled = [i for i, x in enumerate(d) if not x] if any(d) and not all(d) else \
            list(range(len(self.runs)))
        self.rescaled = len(self.scaled) < len(self.runs)

    def label(self, i: int) -> str:
        s = self.runs[i][0]
        return short(s) + (f" (diverged at {s['diverged']['time']:.3f} s)"
                           if self.diverged[i] else "")

    def save(self, fig, name: str) -> None:
        fig.tight_layout()
        fig.savefig(self.out / name, dpi=110)
        self.names.append(name)


def _tracking(R: _Runs) -> None:
    """Figure 4: the path in the task plane."""
    from matplotlib.figure import Figure

    runs, task, units = R.runs, R.task, R.units
    fig = Figure(figsize=(5.5, 5))
    ax = fig.subplots()
    s0, a0 = runs[0]
    ax.plot(a0["x_d"][:, 0], a0["x_d"][:, 1], "k--", lw=1.5, label="desired x_d")
    for i, (_, a) in enumerate(runs):
        line, = ax.plot(a["x"][:, 0], a["x"][:, 1], lw=1, label=R.label(i))
        if R.diverged[i] and len(a["x"]):
            ax.plot(a["x"][-1, 0], a["x"][-1, 1], "x", color=line.get_color(), ms=8)
    if R.rescaled:
        xs = [runs[i][1]["x"][:, 0] for i in R.scaled] + [a0["x_d"][:, 0]]
        ys = [runs[i][1]["x"][:, 1] for i in R.scaled] + [a0["x_d"][:, 1]]
        lo_x, hi_x = min(v.min() for v in xs), max(v.max() for v in xs)
        pad = 0.1 * max(hi_x - lo_x, 1e-9)
        ax.set_xlim(lo_x - pad, hi_x + pad)
        _fit(ax, ys)
    ax.set_xlabel(f"{task[0]} ({units[0]})")
    ax.set_ylabel(f"{task[1]} ({units[1]})")
    # fixed limits (a diverged run left out of the scale) keep their box; else the data
    # limits adapt to the equal aspect
    ax.set_aspect("equal", adjustable="box" if R.rescaled else "datalim")
    ax.set_title("End-effector path in the task plane")
    ax.legend(fontsize=8)
    R.save(fig, "fig4_tracking.png")


def _stacked(R: _Runs, rows: int, series, ylabel, title: str, name: str, height: float
             ) -> None:
    """One panel per coordinate (or joint), every run in each panel."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, height * rows))
    axes = np.atleast_1d(fig.subplots(rows, 1, sharex=True))
    for i, axi in enumerate(axes):
        for r, (_, a) in enumerate(R.runs):
            line, = axi.plot(a["t"], series(a, i), lw=1, label=R.label(r))
            if R.diverged[r] and len(a["t"]):
                axi.plot(a["t"][-1], series(a, i)[-1], "x", color=line.get_color(), ms=7)
        if R.rescaled:
            _fit(axi, [series(R.runs[r][1], i) for r in R.scaled])
        axi.set_ylabel(ylabel(i))
        axi.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    R.save(fig, name)


def _task_errors(R: _Runs) -> None:
    """Figure 5: the task errors (a pose task's log holds its error dx, the orientation
    rows log(R R_d^T))."""
    task, units = R.task, R.units
    _stacked(R, len(task),
             lambda a, i: a["dx"][:, i] if "dx" in a else a["x"][:, i] - a["x_d"][:, i],
             lambda i: f"{task[i]} - {task[i]}_d ({units[i]})", "Task-space tracking errors",
             "fig5_task_errors.png", 2.2)


def _torques(R: _Runs) -> None:
    """Figure 6: the joint torques."""
    _stacked(R, R.runs[0][1]["tau"].shape[1], lambda a, i: a["tau"][:, i],
             lambda i: f"tau{i + 1} (N m)", "Joint torques", "fig6_torques.png", 2.0)


def _estimates(R: _Runs) -> None:
    """Figure 7: the parameter estimates relative to the truth."""
    from matplotlib.figure import Figure

    runs = R.runs
    fig = Figure(figsize=(7, 6))
    ad, ak = fig.subplots(2, 1, sharex=True)
    fit_d, fit_k = [], []
    for r, (s, a) in enumerate(runs):
        truth_d = np.array(s["truth"]["a_d"])
        truth_k = np.array(s["truth"]["a_k"])
        ratio_d = a["a_d_hat"] / np.where(truth_d == 0, 1, truth_d)
        ratio_k = a["a_k_hat"] / np.where(truth_k == 0, 1, truth_k)
        if r in R.scaled:
            fit_d.append(ratio_d.ravel())
            fit_k.append(ratio_k.ravel())
        # one run: a colour per parameter; several: a colour per run, so runs compare
        colour = None if len(runs) == 1 else f"C{r % 10}"
        for j in range(ratio_d.shape[1]):
            ad.plot(a["t"], ratio_d[:, j], lw=0.8, color=colour,
                    label=f"{short(s)} {s['truth']['a_d_names'][j]}" if len(runs) == 1 else
                    (short(s) if j == 0 else None))
        for j in range(ratio_k.shape[1]):
            ak.plot(a["t"], ratio_k[:, j], lw=1, label=f"{short(s)} "
                    f"{s['truth']['a_k_names'][j]}")
    if R.rescaled:
        _fit(ad, fit_d)
        _fit(ak, fit_k)
    ad.set_ylabel("a_d_hat / a_d (-)")
    ak.set_ylabel("a_k_hat / a_k (-)")
    ak.set_xlabel("t (s)")
    ad.legend(fontsize=7, ncol=3)
    ak.legend(fontsize=7, ncol=2)
    ad.grid(alpha=0.3)
    ak.grid(alpha=0.3)
    fig.suptitle("Parameter estimates (1 = true value)")
    R.save(fig, "fig7_estimates.png")


FIGURES = (_tracking, _task_errors, _torques, _estimates)


def figures(runs: list[tuple[dict, dict]], out: Path) -> list[str]:
    """Figures 4-7 analogues for (summary, log arrays) pairs; returns the file names."""
    R = _Runs(runs, out)
    for draw in FIGURES:
        draw(R)
    return R.names
