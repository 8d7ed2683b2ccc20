"""What a sweep writes: the table of every run (runs.csv, and runs.parquet where pyarrow
is installed), sweep.json, tables.md and figures of convergence against the varied
keys, the error distributions and the stability region, RV and RVS side by side."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

BINS = 8


def write_table(out: Path, rows: list[dict], cols: list[str]) -> list[str]:
    """runs.csv (numbers in shortest round-trip form, NaN as empty) and runs.parquet;
    returns the files written."""
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r[c]) for c in cols])
    files = ["runs.csv"]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return files
    data = {c: [r[c] for r in rows] for c in cols}
    for c in cols:  # NaN -> null where a float column has no value
        if data[c] and isinstance(data[c][0], float):
            data[c] = [None if isinstance(v, float) and math.isnan(v) else v for v in data[c]]
    pq.write_table(pa.table(data), out / "runs.parquet")
    return files + ["runs.parquet"]


def _cell(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def rates(rows: list[dict], controllers: list[str]) -> dict:
    """Per controller: runs, converged, diverged, rejected, the convergence rate and the
    final-error quantiles of the converged runs."""
    out = {}
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        conv = [r["final_position_error"] for r in mine if r["converged"]]
        turn = [r["final_orientation_error"] for r in mine if r["converged"]
                and math.isfinite(r.get("final_orientation_error", math.nan))]
        out[c] = {"runs": len(mine),
                  "converged": len(conv),
                  "diverged": sum(r["status"] == "diverged" for r in mine),
                  "not_converged": sum(r["status"] == "not converged" for r in mine),
                  "rejected": sum(r["status"] == "rejected" for r in mine),
                  "convergence_rate": len(conv) / len(mine) if mine else None,
                  "final_error_quantiles": _quantiles(conv),
                  # pose packages only: the orientation error of the same converged runs
                  "final_orientation_quantiles": _quantiles(turn)}
    return out


QUANTILES = ("p05", "p50", "p95")


def _quantiles(values: list[float]) -> dict:
    """p05, p50, p95 of ``values`` ({} when there are none)."""
    if not values:
        return {}
    return dict(zip(QUANTILES, (float(x) for x in np.quantile(values, [0.05, 0.5, 0.95])),
                    strict=True))


def _milli(q: dict) -> str:
    """'p05 / p50 / p95' in thousandths (mm of m, mrad of rad), or '-'."""
    return " / ".join(f"{q[k] * 1e3:.4g}" for k in QUANTILES) if q else "-"


def tables(meta: dict) -> str:
    # a pose package's converged runs carry an orientation error: one more column
    pose = any(s.get("final_orientation_quantiles") for s in meta["rates"].values())
    head = " orientation p05 / p50 / p95 (mrad) |" if pose else ""
    lines = [f"# Sweep {meta['name']}: {meta['scenario']} on {meta['robot']}", "",
             f"{meta['completed']} of {meta['planned']} runs, mode {meta['mode']}, seed "
             f"{meta['seed']}, {meta['duration']:g} s each; converged: final position error "
             f"< {meta['tolerance'] * 1e3:g} mm"
             + (f", final orientation error < {meta['orientation_tolerance'] * 1e3:g} mrad"
                if pose and meta.get("orientation_tolerance") is not None else "")
             + " and no divergence.", "",
             "Varied: " + ", ".join(f"`{v}`" for v in meta["vary"]), "",
             "| controller | runs | converged | rate | diverged | not converged | rejected "
             "| final error p05 / p50 / p95 (mm) |" + head,
             "|---|---:|---:|---:|---:|---:|---:|---|" + ("---|" if pose else "")]
    for c, s in meta["rates"].items():
        qs = _milli(s["final_error_quantiles"])
        rate = f"{100 * s['convergence_rate']:.1f} %" if s["convergence_rate"] is not None \
            else "-"
        row = (f"| {c.upper()} | {s['runs']} | {s['converged']} | {rate} | "
               f"{s['diverged']} | {s['not_converged']} | {s['rejected']} | {qs} |")
        if pose:
            row += f" {_milli(s.get('final_orientation_quantiles') or {})} |"
        lines.append(row)
    if meta.get("interrupted"):
        lines += ["", f"INTERRUPTED: {meta['interrupted']}; the table holds the runs that "
                      "finished."]
    return "\n".join(lines) + "\n"


def _edges(values: np.ndarray, log: bool) -> np.ndarray:
    lo, hi = float(values.min()), float(values.max())
    if lo == hi:
        return np.array([lo, hi])
    return np.geomspace(lo, hi, BINS + 1) if log else np.linspace(lo, hi, BINS + 1)


def _label(key: str) -> str:
    from .plan import UNITS

    return f"{key} ({UNITS[key]})" if key in UNITS else key


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float, float]:
    """The rate k/n and its Wilson score interval (95 % at z = 1.96): well behaved at
    0 and n successes and for the few runs a bin holds, where the normal interval is
    not (E. B. Wilson, J. Am. Stat. Assoc. 22, 1927)."""
    if n == 0:
        return math.nan, math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    # the interval holds the rate: rounding put centre + half 1e-16 below p = 1 (and a
    # negative error bar, which matplotlib refuses)
    return p, min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half))


def _log_axis(ax, axis: str) -> None:
    """A log axis labelled at its decades only (minor labels overlap on narrow panels)."""
    from matplotlib.ticker import NullFormatter

    getattr(ax, f"set_{axis}scale")("log")
    getattr(ax, f"{axis}axis").set_minor_formatter(NullFormatter())


def _convergence(save, rows: list[dict], by: dict, varies: list, controllers: list[str]
                 ) -> None:
    """convergence.png: the convergence rate against each varied key (binned), one panel
    per key, with its 95 % Wilson interval and the runs each point stands on."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * len(varies), 3.6))
    axes = np.atleast_1d(fig.subplots(1, len(varies)))
    for ax, v in zip(axes, varies, strict=True):
        allv = np.array([r[v.key] for r in rows])
        discrete = bool(v.values) or len(np.unique(allv)) <= BINS
        for ci, c in enumerate(controllers):
            x = np.array([r[v.key] for r in by[c]])
            ok = np.array([r["converged"] for r in by[c]], bool)
            if discrete:
                centers = np.unique(allv)
                members = [x == u for u in centers]
            else:
                e = _edges(allv, v.log)
                idx = np.clip(np.searchsorted(e, x, side="right") - 1, 0, len(e) - 2)
                centers = np.sqrt(e[:-1] * e[1:]) if v.log else 0.5 * (e[:-1] + e[1:])
                members = [idx == i for i in range(len(e) - 1)]
            counts = [int(m.sum()) for m in members]
            stats = np.array([wilson(int(ok[m].sum()), int(m.sum())) for m in members])
            rate, lo, hi = 100 * stats[:, 0], 100 * stats[:, 1], 100 * stats[:, 2]
            bars = [np.maximum(rate - lo, 0.0), np.maximum(hi - rate, 0.0)]  # NaN: empty bin
            line = ax.errorbar(centers, rate, yerr=bars, fmt="o-",
                               capsize=3, label=f"{c.upper()} (95 % Wilson interval)")
            for xc, yc, nc in zip(centers, rate, counts, strict=True):
                if nc and math.isfinite(yc):  # the runs each point stands on
                    ax.annotate(f"{nc}", (xc, yc), textcoords="offset points",
                                xytext=(4, 6 - 14 * ci), fontsize=6,
                                color=line[0].get_color())
        if v.log:
            _log_axis(ax, "x")
        ax.set_ylim(-5, 105)
        ax.set_xlabel(_label(v.key))
        ax.set_ylabel("converged (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Convergence rate against the varied values (numbers: runs per point)")
    save(fig, "convergence.png")


def figures(rows: list[dict], varies: list, controllers: list[str], out: Path,
            tolerance: float | None = None) -> list[str]:
    """convergence.png, errors.png and (two or more keys) stability.png."""
    from matplotlib.figure import Figure

    names: list[str] = []
    if not rows:
        return names

    def save(fig, name: str) -> None:
        if fig.get_layout_engine() is None:
            fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        names.append(name)

    by = {c: [r for r in rows if r["controller"] == c] for c in controllers}
    if varies:
        _convergence(save, rows, by, varies, controllers)
    # distribution of the final position error, per controller (log scale)
    fig = Figure(figsize=(6, 3.8))
    ax = fig.subplots()
    finite = [r["final_position_error"] for r in rows if not r["diverged"] and
              math.isfinite(r["final_position_error"]) and r["final_position_error"] > 0]
    if finite:
        e = np.geomspace(min(finite), max(finite) * 1.0001, 30) if min(finite) < max(finite) \
            else np.array([min(finite) * 0.9, min(finite) * 1.1])
        for c in controllers:
            vals = [r["final_position_error"] for r in by[c]
                    if math.isfinite(r["final_position_error"]) and
                    r["final_position_error"] > 0 and not r["diverged"]]
            nd = sum(r["diverged"] for r in by[c])
            ax.hist(vals, bins=e, alpha=0.55, label=f"{c.upper()} ({nd} diverged, not shown)")
        ax.set_xscale("log")
    if tolerance:
        ax.axvline(tolerance, color="k", ls="--", lw=1,
                   label=f"tolerance {tolerance * 1e3:g} mm: converged left of it")
    ax.set_xlabel("final position error (m)")
    ax.set_ylabel("runs")
    ax.set_title("Final position error of the runs that did not diverge")
    ax.legend(fontsize=8)
    save(fig, "errors.png")
    # the stability region over two keys (alpha and K_scale when both vary)
    keys = [v.key for v in varies]
    pair = ["alpha", "K_scale"] if {"alpha", "K_scale"} <= set(keys) else keys[:2]
    if len(pair) == 2:
        logs = {v.key: v.log for v in varies}
        fig = Figure(figsize=(4.6 * len(controllers) + 1.4, 4.2), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, len(controllers)))
        marks = {"converged": ("o", "tab:green"), "not converged": ("s", "tab:orange"),
                 "diverged": ("x", "tab:red"), "rejected": ("^", "tab:gray")}
        for ax, c in zip(axes, controllers, strict=True):
            for status, (m, col) in marks.items():
                pts = [(r[pair[0]], r[pair[1]]) for r in by[c] if r["status"] == status]
                if pts:
                    a = np.array(pts)
                    ax.scatter(a[:, 0], a[:, 1], marker=m, c=col, s=18, label=status)
            for axis, k in (("x", pair[0]), ("y", pair[1])):
                if logs[k]:
                    _log_axis(ax, axis)
            ax.set_xlabel(_label(pair[0]))
            ax.set_ylabel(_label(pair[1]))
            ax.set_title(c.upper())
        # one legend for the panels, beside them: inside, it hid points
        handles = {h.get_label(): h for ax in axes for h in ax.collections}
        fig.legend(list(handles.values()), list(handles), fontsize=7, loc="outside right")
        fig.suptitle(f"Where each controller converges over {pair[0]} and {pair[1]}")
        save(fig, "stability.png")
    return names
