"""Tables (Markdown, pasteable) and figures (PNG) of one run or of several side by side.

The analogues of the paper's Tables 1-3 and Figures 4-7; one run is a comparison
of one, so ``hil-run sil`` and ``hil-run compare`` share every function here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import paper
from .metrics import TABLE_ROWS, windows


def _label(s: dict) -> str:
    return f"{s['controller'].upper()} ({s['scenario']}, {s['mode']}, {s['precision']})"


def _short(s: dict) -> str:
    return s.get("label") or f"{s['controller'].upper()} {s['scenario']}"


def tables(runs: list[dict]) -> str:
    """Tables 1-3 for ``runs`` (summary dicts), with the paper's columns where they apply."""
    task = runs[0]["task"]
    out = ["# Closed-loop results", ""]
    for s in runs:
        div = s["diverged"]
        state = (f"**diverged** at t = {div['time']:.3f} s ({div['reason']})"
                 if div["diverged"] else "converged run, no divergence")
        out.append(f"- {_short(s)}: {_label(s)}, robot {s['robot']}, Ts = {s['ts'] * 1e3:g} ms"
                   f", {state}")
    out.append("")
    papers = [(s, paper.applies(s["robot"], s["controller"], s["scenario"])) for s in runs]

    def table(title: str, key: str, names: list[str], unit: str, paper_rows) -> None:
        # one sub-table per coordinate/joint: runs side by side, the paper's beside each
        digits = 4 if unit == "N m" else 6
        for i, name in enumerate(names):
            out.extend([f"## {title}: {name}", ""])
            head = ["t (s)"]
            for s, has_paper in papers:
                head.append(f"ours: {_short(s)}")
                if has_paper:
                    head.append(f"the paper's {s['controller'].upper()} (printed)")
            out.append("| " + " | ".join(head) + " |")
            out.append("|" + "---|" * len(head))
            for r in range(max(len(s["per_second"]) for s in runs)):
                cells = [str(r + 1)]
                for s, has_paper in papers:
                    ps = s["per_second"]
                    cells.append(f"{ps[r][key][i]:.{digits}f}" if r < len(ps) else "-")
                    if has_paper:
                        rows = paper_rows[s["controller"]]
                        cells.append(f"{rows[r][i]:.4f}" if r < len(rows) else "-")
                out.append("| " + " | ".join(cells) + " |")
            out.append("")

    units = ["m" if t in ("x", "y", "z") else "rad" for t in task]
    longest = max(len(s["per_second"]) for s in runs)
    if longest > TABLE_ROWS:  # longer than a screen: windows instead of every second
        out.extend(_window_tables(runs, task, units))
        return "\n".join(out)
    table("Table 1: absolute task error |x - x_d| at each second", "task_error",
          [f"{t} ({u})" for t, u in zip(task, units, strict=True)], "m", paper.TABLE1_ERROR)
    table("Table 2: torque magnitude |tau| at each second", "torque",
          [f"joint {i + 1} (N m)" for i in range(len(runs[0]["per_second"][0]["torque"]))]
          if runs[0]["per_second"] else [], "N m", paper.TABLE2_TORQUE)
    out.extend(["## Table 3: means of the per-second samples", ""])
    head = ["run"] + [f"{t} err" for t in task] + ["position err (m)"] + \
        [f"J{i + 1} torque" for i in range(len(runs[0]["average"].get("torque", [])))] + \
        ["RMS pos err 5-10 s (m)", "final pos err (m)", "faults"]
    out.append("| " + " | ".join(head) + " |")
    out.append("|" + "---|" * len(head))
    for s, has_paper in papers:
        a = s["average"]
        faults = ", ".join(f"{k} {v['steps']}" for k, v in s["faults"].items()) or "none"
        if a:
            rms = s["rms_position_error_5_10"]
            out.append("| " + " | ".join(
                [f"ours: {_short(s)}"] + [f"{v:.6f}" for v in a["task_error"]]
                + [f"{a['position_error']:.6f}"] + [f"{v:.4f}" for v in a["torque"]]
                + [f"{rms:.6f}" if rms is not None else "-",
                   f"{s['final_position_error']:.6f}", faults]) + " |")
        else:
            why = (f"diverged at t = {s['diverged']['time']:.3f} s" if s["diverged"]["diverged"]
                   else "shorter than 1 s")
            out.append("| " + " | ".join([_short(s), f"{why}: no per-second samples"]
                                         + ["-"] * (len(head) - 3) + [faults]) + " |")
        if has_paper:
            p3 = paper.TABLE3_AVERAGE[s["controller"]]
            out.append("| " + " | ".join(
                [f"the paper's {s['controller'].upper()} (printed)"]
                + [f"{v:.4f}" for v in p3["error"]]
                + ["-"] + [f"{v:.4f}" for v in p3["torque"]] + ["-", "-", "-"]) + " |")
    out.append("")
    return "\n".join(out)


MAX_POINTS = 5000


def _thin(arrays: dict) -> dict:
    stride = max(1, len(arrays["t"]) // MAX_POINTS)
    return {k: v[::stride] for k, v in arrays.items()} if stride > 1 else arrays


def _window_tables(runs: list[dict], task: list[str], units: list[str]) -> list[str]:
    """Tables 1-3 of a long run: the per-second samples in windows (summary.json keeps
    every second)."""
    out = ["## Tables 1-2 by window: means (max) of the per-second samples", ""]
    for s in runs:
        out.extend([f"### {_short(s)}", ""])
        head = ["window (s)", "position err (m)", "max pos err (m)"] + \
            [f"{t} err ({u})" for t, u in zip(task, units, strict=True)] + \
            [f"J{i + 1} torque (N m)" for i in range(len(s["average"].get("torque", [])))]
        out.append("| " + " | ".join(head) + " |")
        out.append("|" + "---|" * len(head))
        for w in s.get("windows") or windows(s["per_second"]):
            out.append("| " + " | ".join(
                [f"{w['from']:g}-{w['to']:g}", f"{w['mean_position_error']:.6f}",
                 f"{w['max_position_error']:.6f}"] + [f"{v:.6f}" for v in w["mean_task_error"]]
                + [f"{v:.4f}" for v in w["mean_torque"]]) + " |")
        out.append("")
    out.extend(["## Table 3: whole run", "", "| run | mean pos err over every step (m) | "
                "final pos err (m) | faults |", "|---|---|---|---|"])
    for s in runs:
        faults = ", ".join(f"{k} {v['steps']}" for k, v in s["faults"].items()) or "none"
        mean, final = s.get("mean_position_error"), s.get("final_position_error")
        out.append(f"| {_short(s)} | {mean if mean is None else f'{mean:.6f}'} | "
                   f"{final if final is None else f'{final:.6f}'} | {faults} |")
    out.append("")
    return out


def figures(runs: list[tuple[dict, dict]], out: Path) -> list[str]:
    """Figures 4-7 analogues for (summary, log arrays) pairs; returns the file names."""
    # Figure objects without pyplot: no global backend is chosen or changed, so this
    # runs the same on a headless machine and inside a user's notebook session
    from matplotlib.figure import Figure

    task = runs[0][0]["task"]
    names = []
    # a figure of a long run draws at most ~MAX_POINTS points per line
    runs = [(s, _thin(a)) for s, a in runs]

    def save(fig, name: str) -> None:
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        names.append(name)

    units = ["m" if t in ("x", "y", "z") else "rad" for t in task]
    # a diverged run beside converged ones must not set the scale: the axes fit the
    # converged runs, the diverged one is drawn as far as it stays inside, and a cross
    # marks where it diverged (its label says when)
    diverged = [bool(s["diverged"]["diverged"]) for s, _ in runs]
    scaled = [i for i, d in enumerate(diverged) if not d] if any(diverged) and \
        not all(diverged) else list(range(len(runs)))

    def label(i: int) -> str:
        s = runs[i][0]
        return _short(s) + (f" (diverged at {s['diverged']['time']:.3f} s)" if diverged[i]
                            else "")

    def fit(axi, values: list[np.ndarray]) -> None:
        data = np.concatenate([v[np.isfinite(v)] for v in values]) if values else []
        if len(data):
            lo, hi = float(np.min(data)), float(np.max(data))
            pad = 0.05 * (hi - lo) if hi > lo else max(1e-12, 0.05 * abs(hi) or 1e-6)
            axi.set_ylim(lo - pad, hi + pad)

    # Figure 4: the task plane
    fig = Figure(figsize=(5.5, 5))
    ax = fig.subplots()
    s0, a0 = runs[0]
    ax.plot(a0["x_d"][:, 0], a0["x_d"][:, 1], "k--", lw=1.5, label="desired x_d")
    for i, (_, a) in enumerate(runs):
        line, = ax.plot(a["x"][:, 0], a["x"][:, 1], lw=1, label=label(i))
        if diverged[i] and len(a["x"]):
            ax.plot(a["x"][-1, 0], a["x"][-1, 1], "x", color=line.get_color(), ms=8)
    if len(scaled) < len(runs):
        xs = [runs[i][1]["x"][:, 0] for i in scaled] + [a0["x_d"][:, 0]]
        ys = [runs[i][1]["x"][:, 1] for i in scaled] + [a0["x_d"][:, 1]]
        lo_x, hi_x = min(v.min() for v in xs), max(v.max() for v in xs)
        pad = 0.1 * max(hi_x - lo_x, 1e-9)
        ax.set_xlim(lo_x - pad, hi_x + pad)
        fit(ax, ys)
    ax.set_xlabel(f"{task[0]} ({units[0]})")
    ax.set_ylabel(f"{task[1]} ({units[1]})")
    # fixed limits (a diverged run left out of the scale) keep their box; else the data
    # limits adapt to the equal aspect
    ax.set_aspect("equal", adjustable="box" if len(scaled) < len(runs) else "datalim")
    ax.set_title("End-effector path in the task plane")
    ax.legend(fontsize=8)
    save(fig, "fig4_tracking.png")

    def stacked(rows: int, series, ylabel, title: str, name: str, height: float) -> None:
        """One panel per coordinate (or joint), every run in each panel."""
        fig = Figure(figsize=(7, height * rows))
        axes = fig.subplots(rows, 1, sharex=True)
        axes = np.atleast_1d(axes)
        for i, axi in enumerate(axes):
            for r, (_, a) in enumerate(runs):
                line, = axi.plot(a["t"], series(a, i), lw=1, label=label(r))
                if diverged[r] and len(a["t"]):
                    axi.plot(a["t"][-1], series(a, i)[-1], "x", color=line.get_color(), ms=7)
            if len(scaled) < len(runs):
                fit(axi, [series(runs[r][1], i) for r in scaled])
            axi.set_ylabel(ylabel(i))
            axi.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        axes[-1].set_xlabel("t (s)")
        fig.suptitle(title)
        save(fig, name)

    # Figures 5/6: task errors; Figure 7: torques
    # a pose task's log holds its error dx (the orientation rows log(R R_d^T))
    stacked(len(task), lambda a, i: a["dx"][:, i] if "dx" in a else a["x"][:, i] - a["x_d"][:, i],
            lambda i: f"{task[i]} - {task[i]}_d ({units[i]})", "Task-space tracking errors",
            "fig5_task_errors.png", 2.2)
    stacked(runs[0][1]["tau"].shape[1], lambda a, i: a["tau"][:, i], lambda i: f"tau{i + 1} (N m)",
            "Joint torques", "fig6_torques.png", 2.0)

    # parameter estimates relative to the truth
    fig = Figure(figsize=(7, 6))
    ad, ak = fig.subplots(2, 1, sharex=True)
    fit_d, fit_k = [], []
    for r, (s, a) in enumerate(runs):
        truth_d = np.array(s["truth"]["a_d"])
        truth_k = np.array(s["truth"]["a_k"])
        ratio_d = a["a_d_hat"] / np.where(truth_d == 0, 1, truth_d)
        ratio_k = a["a_k_hat"] / np.where(truth_k == 0, 1, truth_k)
        if r in scaled:
            fit_d.append(ratio_d.ravel())
            fit_k.append(ratio_k.ravel())
        # one run: a colour per parameter; several: a colour per run, so runs compare
        colour = None if len(runs) == 1 else f"C{runs.index((s, a)) % 10}"
        for j in range(ratio_d.shape[1]):
            ad.plot(a["t"], ratio_d[:, j], lw=0.8, color=colour,
                    label=f"{_short(s)} {s['truth']['a_d_names'][j]}" if len(runs) == 1 else
                    (_short(s) if j == 0 else None))
        for j in range(ratio_k.shape[1]):
            ak.plot(a["t"], ratio_k[:, j], lw=1, label=f"{_short(s)} "
                    f"{s['truth']['a_k_names'][j]}")
    if len(scaled) < len(runs):
        fit(ad, fit_d)
        fit(ak, fit_k)
    ad.set_ylabel("a_d_hat / a_d (-)")
    ak.set_ylabel("a_k_hat / a_k (-)")
    ak.set_xlabel("t (s)")
    ad.legend(fontsize=7, ncol=3)
    ak.legend(fontsize=7, ncol=2)
    ad.grid(alpha=0.3)
    ak.grid(alpha=0.3)
    fig.suptitle("Parameter estimates (1 = true value)")
    save(fig, "fig7_estimates.png")
    return names
