"""Tables (Markdown, pasteable) of one run or of several side by side: the analogues
of the paper's Tables 1-3, with the paper's printed numbers beside ours where its
scenario applies, and windows for a run longer than a screen."""

from __future__ import annotations

from contract.task import unit

from . import paper
from .metrics import TABLE_ROWS, windows


def label(s: dict) -> str:
    return f"{s['controller'].upper()} ({s['scenario']}, {s['mode']}, {s['precision']})"


def short(s: dict) -> str:
    """A run's name in legends and tables: controller, scenario, and the mode and
    precision (a SIL double and a PIL float run of one scenario must not look alike)."""
    if s.get("label"):
        return s["label"]
    how = " ".join(x for x in (s.get("mode", "").upper(), s.get("precision", "")) if x)
    return f"{s['controller'].upper()} {s['scenario']}" + (f" ({how})" if how else "")


def tables(runs: list[dict]) -> str:
    """Tables 1-3 for ``runs`` (summary dicts), with the paper's columns where they apply."""
    task = runs[0]["task"]
    out = ["# Closed-loop results", ""]
    for s in runs:
        div = s["diverged"]
        state = (f"**diverged** at t = {div['time']:.3f} s ({div['reason']})"
                 if div["diverged"] else "converged run, no divergence")
        out.append(f"- {short(s)}: {label(s)}, robot {s['robot']}, Ts = {s['ts'] * 1e3:g} ms"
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
                # "ours" only beside the paper's numbers: a user's arm has no "theirs"
                head.append(f"ours: {short(s)}" if has_paper else short(s))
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

    units = [unit(t) for t in task]
    # the paper's framing (Table 1-3, beside its printed numbers) for the paper's
    # scenarios only; any other run gets plain titles
    framed = any(has for _, has in papers)
    t1, t2, t3 = ("Table 1: ", "Table 2: ", "Table 3: ") if framed else ("", "", "")
    longest = max(len(s["per_second"]) for s in runs)
    if longest > TABLE_ROWS:  # longer than a screen: windows instead of every second
        out.extend(_window_tables(runs, task, units))
        return "\n".join(out)
    table(f"{t1}absolute task error |x - x_d| at each second", "task_error",
          [f"{t} ({u})" for t, u in zip(task, units, strict=True)], "m", paper.TABLE1_ERROR)
    table(f"{t2}torque magnitude |tau| at each second", "torque",
          [f"joint {i + 1} (N m)" for i in range(len(runs[0]["per_second"][0]["torque"]))]
          if runs[0]["per_second"] else [], "N m", paper.TABLE2_TORQUE)
    out.extend([f"## {t3}means of the per-second samples", ""])
    windows = {_rms_window(s)[1] for s, _ in papers}
    rms_head = f"RMS pos err {windows.pop()} (m)" if len(windows) == 1 else "RMS pos err (m)"
    head = ["run"] + [f"{t} err" for t in task] + ["position err (m)"] + \
        [f"J{i + 1} torque" for i in range(len(runs[0]["average"].get("torque", [])))] + \
        [rms_head, "final pos err (m)", "faults"]
    out.append("| " + " | ".join(head) + " |")
    out.append("|" + "---|" * len(head))
    for s, has_paper in papers:
        a = s["average"]
        faults = ", ".join(f"{k} {v['steps']}" for k, v in s["faults"].items()) or "none"
        if a:
            rms, span = _rms_window(s)
            rms_cell = "-" if rms is None else (f"{rms:.6f}" if rms_head.endswith(
                f"{span} (m)") else f"{rms:.6f} ({span})")
            out.append("| " + " | ".join(
                [f"ours: {short(s)}" if framed else short(s)]
                + [f"{v:.6f}" for v in a["task_error"]]
                + [f"{a['position_error']:.6f}"] + [f"{v:.4f}" for v in a["torque"]]
                + [rms_cell,
                   f"{s['final_position_error']:.6f}", faults]) + " |")
        else:
            why = (f"diverged at t = {s['diverged']['time']:.3f} s" if s["diverged"]["diverged"]
                   else "shorter than 1 s")
            out.append("| " + " | ".join([short(s), f"{why}: no per-second samples"]
                                         + ["-"] * (len(head) - 3) + [faults]) + " |")
        if has_paper:
            p3 = paper.TABLE3_AVERAGE[s["controller"]]
            out.append("| " + " | ".join(
                [f"the paper's {s['controller'].upper()} (printed)"]
                + [f"{v:.4f}" for v in p3["error"]]
                + ["-"] + [f"{v:.4f}" for v in p3["torque"]] + ["-", "-", "-"]) + " |")
    out.append("")
    return "\n".join(out)


def _rms_window(s: dict) -> tuple[float | None, str]:
    """A run's RMS position error and its window's text (the paper's 5-10 s, or the
    run's second half; summaries written before windows were per run: 5-10 s)."""
    w = s.get("rms_position_error_window")
    if not w:
        return s.get("rms_position_error_5_10"), "5-10 s"
    return w["value"], f"{w['from']:g}-{w['to']:g} s"


def _window_tables(runs: list[dict], task: list[str], units: list[str]) -> list[str]:
    """Tables 1-3 of a long run: the per-second samples in windows (summary.json keeps
    every second)."""
    out = ["## Tables 1-2 by window: means (max) of the per-second samples", ""]
    for s in runs:
        out.extend([f"### {short(s)}", ""])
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
        out.append(f"| {short(s)} | {mean if mean is None else f'{mean:.6f}'} | "
                   f"{final if final is None else f'{final:.6f}'} | {faults} |")
    out.append("")
    return out


def one_line(s: dict) -> str:
    """The console's line of a run: the controller, how it ended, faults and speed."""
    div = s["diverged"]
    stop = s.get("interrupted") or {}
    if div["diverged"]:
        state = f"DIVERGED at t = {div['time']:.3f} s ({div['reason']})"
    elif s.get("final_position_error") is None:
        state = "no step simulated"
    else:
        mean = s.get("mean_position_error")
        mean_text = (f"mean {mean * 1e3:.4f} mm (per-second samples)" if mean is not None
                     else f"mean {s['mean_position_error_every_step'] * 1e3:.4f} mm (every "
                          "step; shorter than 1 s)")
        state = f"final position error {s['final_position_error'] * 1e3:.4f} mm, {mean_text}"
        if s.get("final_orientation_error") is not None:
            state += f", orientation {s['final_orientation_error'] * 1e3:.3f} mrad"
    if stop.get("interrupted"):
        state = f"INTERRUPTED after {s.get('simulated', 0):.3f} s ({stop['reason']}); " + state
    faults = ", ".join(f"{k} x{v['steps']}" for k, v in s["faults"].items()) or "no faults"
    rtf, wall = s.get("real_time_factor"), s.get("wall_time")
    # the loop's own pace (a first run's compile is outside it): "77x real time" read
    # as the command's for a 46 s command, and ".0f" printed 0.46 as "0x"
    factor = f"{rtf:.0f}" if rtf and rtf >= 100 else f"{rtf:.3g}" if rtf else ""
    speed = f", {s.get('simulated', 0):.3g} s simulated in {wall:.3g} s of the loop " \
            f"({factor}x real time)" if rtf and wall else ""
    return f"{s['controller'].upper()} {s['scenario']} ({s['mode']}, {s['precision']}): " \
           f"{state}; {faults}{speed}"
