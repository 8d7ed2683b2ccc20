"""summary.json from a closed-loop log: the paper's per-second samples (Tables 1-3)."""

from __future__ import annotations

import numpy as np

from .loop import Log, position_axes
from .package import Package
from .scenario import Scenario


def fault_counts(flags: np.ndarray, t: np.ndarray, faults: list[dict]) -> dict:
    """Steps that raised each flag, and when it was first raised."""
    out = {}
    for f in faults:
        hit = (flags & f["bit"]) != 0
        if hit.any():
            out[f["name"].lower()] = {"steps": int(hit.sum()),
                                      "first_time": float(t[np.argmax(hit)])}
    return out


def summarise(pkg: Package, scenario: Scenario, log: Log, controller: str, mode: str,
              precision: str, extra: dict | None = None) -> dict:
    arr = log.arrays()
    t, err = arr["t"], np.abs(arr["x"] - arr["x_d"])
    pos = position_axes(pkg)
    pos_err = np.linalg.norm(err[:, pos], axis=1) if pos else np.zeros(len(t))
    ts = scenario.ts
    per_second = []
    for sec in range(1, int(np.floor(scenario.duration + 1e-9)) + 1):
        k = int(round(sec / ts))
        if k >= len(t):  # the final sample of a full run is the last logged step
            if log.diverged or k > len(t):
                break
            k = len(t) - 1
        per_second.append({"t": sec, "task_error": err[k].tolist(),
                           "position_error": float(pos_err[k]),
                           "torque": np.abs(arr["tau"][k]).tolist()})
    average = {}
    if per_second:
        average = {
            "task_error": np.mean([s["task_error"] for s in per_second], axis=0).tolist(),
            "position_error": float(np.mean([s["position_error"] for s in per_second])),
            "torque": np.mean([s["torque"] for s in per_second], axis=0).tolist(),
        }
    window = (t >= 5.0) & (t <= 10.0)
    summary = {
        "generator": "hil-run",
        "controller": controller,
        "mode": mode,
        "precision": precision,
        "robot": pkg.name,
        "scenario": scenario.name,
        "scenario_file": str(scenario.path),
        "ts": ts,
        "duration": scenario.duration,
        "steps": log.steps,
        "task": list(pkg.manifest["task"]),
        "per_second": per_second,
        "average": average,
        "rms_position_error_5_10": float(np.sqrt(np.mean(pos_err[window] ** 2)))
        if window.any() else None,
        "mean_position_error": float(np.mean(pos_err)) if len(t) else None,
        "final_position_error": float(pos_err[-1]) if len(t) else None,
        "max_torque": np.abs(arr["tau"]).max(axis=0).tolist() if len(t) else None,
        "faults": fault_counts(arr["flags"], t, pkg.manifest["controller"]["faults"]),
        "diverged": {"diverged": log.diverged, "time": log.diverged_time,
                     "reason": log.diverged_reason},
        "final_estimates": {
            "a_d_hat": dict(zip(pkg.a_d_names, arr["a_d_hat"][-1].tolist(), strict=True))
            if len(t) else {},
            "a_k_hat": dict(zip(pkg.a_k_names, arr["a_k_hat"][-1].tolist(), strict=True))
            if len(t) else {},
        },
    }
    summary.update(extra or {})
    return summary
