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
DPI = 100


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

    def save(self, fig, name: str, fixed: bool = False) -> None:
        """Write ``fig``; ``fixed``: its margins are set (tight_layout measures every
        tick label, most of a stacked figure's cost)."""
        if not fixed:
            fig.tight_layout()
        fig.savefig(self.out / name, dpi=DPI)
        self.names.append(name)


def _plane(R: _Runs) -> tuple[int, int]:
    """The two task coordinates the circle moves in (trajectory.axes; runs written
    before the summary said so: the first two)."""
    axes = R.runs[0][0].get("trajectory_axes") or [0, 1]
    return int(axes[0]), int(axes[1])


def _tracking(R: _Runs) -> None:
    """Figure 4: the path in the trajectory's own plane; for a spatial arm also the path
    in 3-D, and for a pose task the orientation error over time."""
    from matplotlib.figure import Figure

    runs, task, units = R.runs, R.task, R.units
    i, j = _plane(R)
    xyz = [task.index(c) for c in ("x", "y", "z") if c in task]
    spatial = len(xyz) == 3
    pose = "rx" in task
    panels = 1 + spatial + pose
    fig = Figure(figsize=(5.5 * panels, 5))
    ax = fig.add_subplot(1, panels, 1)
    s0, a0 = runs[0]
    ax.plot(a0["x_d"][:, i], a0["x_d"][:, j], "k--", lw=1.5, label="desired x_d")
    for r, (_, a) in enumerate(runs):
        line, = ax.plot(a["x"][:, i], a["x"][:, j], lw=1, label=R.label(r))
        if R.diverged[r] and len(a["x"]):
            ax.plot(a["x"][-1, i], a["x"][-1, j], "x", color=line.get_color(), ms=8)
    if R.rescaled:
        xs = [runs[r][1]["x"][:, i] for r in R.scaled] + [a0["x_d"][:, i]]
        ys = [runs[r][1]["x"][:, j] for r in R.scaled] + [a0["x_d"][:, j]]
        lo_x, hi_x = min(v.min() for v in xs), max(v.max() for v in xs)
        pad = 0.1 * max(hi_x - lo_x, 1e-9)
        ax.set_xlim(lo_x - pad, hi_x + pad)
        _fit(ax, ys)
    ax.set_xlabel(f"{task[i]} ({units[i]})")
    ax.set_ylabel(f"{task[j]} ({units[j]})")
    # fixed limits (a diverged run left out of the scale) keep their box; else the data
    # limits adapt to the equal aspect
    ax.set_aspect("equal", adjustable="box" if R.rescaled else "datalim")
    ax.set_title(f"End-effector path in the {task[i]}-{task[j]} plane")
    ax.legend(fontsize=8)
    at = 2
    if spatial:
        ax3 = fig.add_subplot(1, panels, at, projection="3d")
        at += 1
        ax3.plot(*(a0["x_d"][:, k] for k in xyz), "k--", lw=1.2, label="desired x_d")
        for r in R.scaled:
            a = runs[r][1]
            ax3.plot(*(a["x"][:, k] for k in xyz), lw=1, label=R.label(r))
        ax3.set_xlabel("x (m)")
        ax3.set_ylabel("y (m)")
        ax3.set_zlabel("z (m)")
        # one scale on the three axes: matplotlib's own stretched a 10 cm circle into
        # an ellipse
        pts = np.vstack([a0["x_d"][:, xyz]] + [runs[r][1]["x"][:, xyz] for r in R.scaled])
        mid = 0.5 * (pts.max(axis=0) + pts.min(axis=0))
        half = 0.5 * max(float(np.max(pts.max(axis=0) - pts.min(axis=0))), 1e-9)
        ax3.set_xlim(mid[0] - half, mid[0] + half)
        ax3.set_ylim(mid[1] - half, mid[1] + half)
        ax3.set_zlim(mid[2] - half, mid[2] + half)
        ax3.set_box_aspect((1, 1, 1))
        ax3.set_title("Path in space")
    if pose:
        rot = [task.index(c) for c in ("rx", "ry", "rz")]
        axo = fig.add_subplot(1, panels, at)
        for r, (_, a) in enumerate(runs):
            dx = a["dx"] if "dx" in a else a["x"] - a["x_d"]
            err = np.linalg.norm(dx[:, rot], axis=1)
            # a start on the orientation held is an exact 0, which a log axis would
            # take down to 1e-12: left out, the axis spans the error there is
            axo.semilogy(a["t"], np.where(err > 0, err, np.nan), lw=1, label=R.label(r))
        axo.set_xlabel("t (s)")
        axo.set_ylabel("|log(R R_d^T)| (rad)")
        axo.set_title("Orientation error")
        axo.grid(alpha=0.3, which="both")
    if panels == 1:  # one plane: fixed margins (tight_layout measures every label)
        fig.subplots_adjust(left=0.17, right=0.97, top=0.93, bottom=0.1)
    R.save(fig, "fig4_tracking.png", fixed=panels == 1)


def _margins(fig, rows: int) -> None:
    """Fixed margins of a stacked figure, in inches turned into fractions, so that a
    tall figure of many joints keeps the same room for its labels."""
    h = fig.get_figheight()
    fig.subplots_adjust(left=0.13, right=0.97, top=1 - 0.45 / h, bottom=0.5 / h,
                        hspace=0.12 + 0.02 * rows)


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
        axi.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))  # short labels
        axi.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    _margins(fig, rows)
    R.save(fig, name, fixed=True)


def _task_errors(R: _Runs) -> None:
    """Figure 5: the task errors (a pose task's log holds its error dx, the orientation
    rows log(R R_d^T))."""
    task, units = R.task, R.units
    # a pose task's orientation rows are log(R R_d^T)'s components, not differences of
    # rx and rx_d
    rows = {"rx": "x", "ry": "y", "rz": "z"}

    def label(i: int) -> str:
        if task[i] in rows:
            return f"log(R R_d^T)_{rows[task[i]]} ({units[i]})"
        return f"{task[i]} - {task[i]}_d ({units[i]})"

    _stacked(R, len(task),
             lambda a, i: a["dx"][:, i] if "dx" in a else a["x"][:, i] - a["x_d"][:, i],
             label, "Task-space tracking errors", "fig5_task_errors.png", 2.2)


def _torques(R: _Runs) -> None:
    """Figure 6: the joint torques, the controller's limits as dashed lines and the
    steps it saturated at as marks on them."""
    from matplotlib.figure import Figure

    n = R.runs[0][1]["tau"].shape[1]
    fig = Figure(figsize=(7, 2.0 * n))
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    limits = R.runs[0][0].get("torque_limits")
    kinds = R.runs[0][0].get("joint_types") or ["revolute"] * n
    drawn = False
    for k, axi in enumerate(axes):
        for r, (s, a) in enumerate(R.runs):
            line, = axi.plot(a["t"], a["tau"][:, k], lw=1, label=R.label(r))
            if R.diverged[r] and len(a["t"]):
                axi.plot(a["t"][-1], a["tau"][-1, k], "x", color=line.get_color(), ms=7)
            bit = s.get("saturated_bit")
            if bit and "flags" in a and limits and limits[k] < 1e29:
                # the flag says a step clipped; the joint at its limit is the one clipped
                hit = (a["flags"].astype(np.int64) & bit).astype(bool) & \
                    (np.abs(a["tau"][:, k]) >= limits[k] * (1 - 1e-6))
                if hit.any():
                    axi.plot(a["t"][hit], a["tau"][hit, k], "|", color=line.get_color(),
                             ms=6, label="saturated" if k == 0 and r == 0 else None)
        if R.rescaled:
            _fit(axi, [R.runs[r][1]["tau"][:, k] for r in R.scaled])
        if limits and limits[k] < 1e29:
            lim = limits[k]
            lo, hi = axi.get_ylim()
            if hi > 0.5 * lim or lo < -0.5 * lim:  # draw the limits where they are near
                drawn = True
                for sign in (1, -1):
                    axi.axhline(sign * lim, color="0.4", ls="--", lw=0.8,
                                label="limit" if k == 0 and sign == 1 else None)
                axi.set_ylim(min(lo, -1.05 * lim), max(hi, 1.05 * lim))
        unit_ = "N" if kinds[k] == "prismatic" else "N m"
        axi.set_ylabel(f"tau{k + 1} ({unit_})")
        axi.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))  # short labels
        axi.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Joint torques" + (" (dashed: the limits)" if drawn else ""))
    _margins(fig, n)
    R.save(fig, "fig6_torques.png", fixed=True)


SMALL_MULTIPLES = 16  # more estimates than this: one small panel each (a 6-joint arm)
MAX_PANELS = 20  # at most this many panels: the estimates that moved most
WORST = 3  # the worst-estimated parameters, named in red
KIND_ORDER = ("inertia", "mixed", "gravity", "friction", "length")


def _ratios(s: dict, a: dict, key: str) -> np.ndarray:
    truth = np.array(s["truth"][key[:3]])
    return a[f"{key}_hat"] / np.where(truth == 0, 1, truth)


def _estimates(R: _Runs) -> None:
    """Figure 7: the parameter estimates relative to the truth. With many of them
    (a 6-joint arm has 20 to 50), one small panel per parameter, the worst-estimated
    (final ratio farthest from 1) named in red; else one panel for a_d and one for a_k.
    One run: a colour per parameter; several: a colour per run, in every panel."""
    p = len(R.runs[0][0]["truth"]["a_d"])
    nk = len(R.runs[0][0]["truth"]["a_k"])
    if p + nk > SMALL_MULTIPLES:
        _estimates_grid(R, p, nk)
    else:
        _estimates_two(R)


def _estimates_two(R: _Runs) -> None:
    from matplotlib.figure import Figure

    runs = R.runs
    fig = Figure(figsize=(7, 6))
    ad, ak = fig.subplots(2, 1, sharex=True)
    fits: dict[str, list] = {"a_d": [], "a_k": []}
    for r, (s, a) in enumerate(runs):
        for key, axi in (("a_d", ad), ("a_k", ak)):
            ratio = _ratios(s, a, key)
            if r in R.scaled:
                fits[key].append(ratio.ravel())
            for j in range(ratio.shape[1]):
                one = len(runs) == 1
                axi.plot(a["t"], ratio[:, j], lw=0.9, color=None if one else f"C{r % 10}",
                         label=s["truth"][f"{key}_names"][j] if one else
                         (short(s) if j == 0 else None))
    if R.rescaled:
        _fit(ad, fits["a_d"])
        _fit(ak, fits["a_k"])
    ad.set_ylabel("a_d_hat / a_d (-)")
    ak.set_ylabel("a_k_hat / a_k (-)")
    ak.set_xlabel("t (s)")
    for axi in (ad, ak):
        axi.axhline(1.0, color="k", lw=0.6)
        if axi.get_legend_handles_labels()[1]:
            axi.legend(fontsize=7, ncol=3)
        else:  # an arm whose lengths are all known: no a_k to estimate
            axi.text(0.5, 0.5, "no uncertain lengths (a_k is empty)", ha="center",
                     va="center", transform=axi.transAxes, fontsize=8, color="0.4")
        axi.grid(alpha=0.3)
    fig.suptitle("Parameter estimates (1 = true value)")
    fig.subplots_adjust(left=0.12, right=0.97, top=0.92, bottom=0.09, hspace=0.1)
    R.save(fig, "fig7_estimates.png", fixed=True)


def _estimates_grid(R: _Runs, p: int, nk: int) -> None:
    """One small panel per estimate; above MAX_PANELS (a 59-parameter arm's 61 panels
    had 5 pt ticks and no formula), the MAX_PANELS that moved most over the run, grouped
    by kind, each titled with its kind and formula."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    s0 = R.runs[0][0]
    truth = s0["truth"]
    names = list(truth["a_d_names"]) + list(truth["a_k_names"])
    kinds = list(truth.get("a_d_kinds") or ["base"] * p) + ["length"] * nk
    formulas = list(truth.get("a_d_formulas") or [""] * p) + [""] * nk
    final_off, moved = np.zeros(len(names)), np.zeros(len(names))
    ratios = []
    for r, (s, a) in enumerate(R.runs):
        ratio = np.hstack([_ratios(s, a, "a_d"), _ratios(s, a, "a_k")])
        ratios.append(ratio)
        if len(ratio) and r in R.scaled:
            final_off = np.maximum(final_off, np.abs(ratio[-1] - 1.0))
            moved = np.maximum(moved, np.max(np.abs(ratio - ratio[0]), axis=0))
    shown = list(range(len(names)))
    if len(names) > MAX_PANELS:
        top = np.argsort(-moved, kind="stable")[:MAX_PANELS]
        order = {k: i for i, k in enumerate(KIND_ORDER)}
        shown = sorted(top, key=lambda k: (order.get(kinds[k], len(order)), k))
    cols = min(5, len(shown))
    rows = -(-len(shown) // cols)
    fig = Figure(figsize=(2.6 * cols, 1.9 * rows + 0.9))
    axes = np.atleast_2d(fig.subplots(rows, cols, sharex=True)).ravel()
    for r, ((s, a), ratio) in enumerate(zip(R.runs, ratios, strict=True)):
        for panel, k in enumerate(shown):
            axes[panel].plot(a["t"], ratio[:, k], lw=0.8, color=f"C{r % 10}",
                             label=short(s) if panel == 0 else None)
    worst = set(np.argsort(-final_off)[:WORST]) if np.any(final_off > 0) else set()
    for panel, axi in enumerate(axes):
        if panel >= len(shown):
            axi.set_visible(False)
            continue
        k = shown[panel]
        head = f"{names[k]} ({kinds[k]})" + (f": {final_off[k]:.2g} off" if k in worst
                                              else "")
        formula = formulas[k] if len(formulas[k]) <= 34 else formulas[k][:31] + "..."
        axi.axhline(1.0, color="k", lw=0.5)
        axi.set_title(head + (f"\n{formula}" if formula else ""), fontsize=7,
                      color="C3" if k in worst else "k")
        axi.tick_params(labelsize=7)
        axi.yaxis.set_major_locator(MaxNLocator(4))
        axi.grid(alpha=0.3)
        if panel >= len(shown) - cols:
            axi.set_xlabel("t (s)", fontsize=7)
    if len(R.runs) > 1:
        axes[0].legend(fontsize=6)
    which = (f"the {len(shown)} of {len(names)} that moved most, by kind" if
             len(shown) < len(names) else f"{p} base, {nk} kinematic")
    fig.suptitle(f"Parameter estimates / true values ({which}; red: the "
                 f"{min(WORST, len(worst))} farthest from 1 at the end)", fontsize=10)
    h = fig.get_figheight()
    fig.subplots_adjust(left=0.05, right=0.99, top=1 - 0.75 / h, bottom=0.45 / h,
                        wspace=0.3, hspace=0.75)
    R.save(fig, "fig7_estimates.png", fixed=True)


FIGURES = (_tracking, _task_errors, _torques, _estimates)


def figures(runs: list[tuple[dict, dict]], out: Path) -> list[str]:
    """Figures 4-7 analogues for (summary, log arrays) pairs; returns the file names."""
    R = _Runs(runs, out)
    for draw in FIGURES:
        draw(R)
    return R.names
