"""summary.json from a closed-loop log: the paper's per-second samples (Tables 1-3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contract.task import orientation_rows, position_axes

from ..loop.record import Log
from ..package import Package
from ..scenario import Scenario
from ..task_error import pose_error

MEAN_DEFINITION = ("mean of the position error |p - p_d| sampled at t = 1, 2, ... s (the "
                   "paper's Table 3); mean_position_error_every_step averages every step")
WINDOWS = 10  # a run longer than TABLE_ROWS seconds is summarised in this many windows
TABLE_ROWS = 20


def windows(per_second: list[dict], count: int = WINDOWS) -> list[dict]:
    """The per-second samples in ``count`` equal windows: mean and max of each."""
    if not per_second:
        return []
    edges = np.linspace(0, len(per_second), min(count, len(per_second)) + 1).round().astype(int)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        rows = per_second[lo:hi]
        pos = [r["position_error"] for r in rows]
        out.append({"from": rows[0]["t"] - 1, "to": rows[-1]["t"],
                    "mean_position_error": float(np.mean(pos)),
                    "max_position_error": float(np.max(pos)),
                    "mean_task_error": np.mean([r["task_error"] for r in rows], axis=0).tolist(),
                    "mean_torque": np.mean([r["torque"] for r in rows], axis=0).tolist()})
    return out


def _sensors(scenario) -> dict:
    plant = getattr(scenario, "plant", None)
    noise = getattr(plant, "noise", None) or {}
    return {"noise": {k: np.asarray(v, float).tolist() for k, v in noise.items()},
            "encoder_counts": getattr(plant, "encoder_counts", None),
            "tau_noise": None if getattr(plant, "tau_noise", None) is None
            else np.asarray(plant.tau_noise, float).tolist()}


def _bit(pkg: Package, name: str) -> int | None:
    return next((f["bit"] for f in pkg.manifest["controller"]["faults"] if f["name"] == name),
                None)


def _per_second(log: Log, arr: dict, step: np.ndarray, signed: np.ndarray,
                pos_err: np.ndarray, ts: float, duration: float) -> list[dict]:
    """The logged values at t = 1, 2, ... s (the last step for a complete run's last
    second), up to where the run was simulated."""
    planned = int(round(duration / ts))
    complete = log.steps == planned and not log.diverged and not log.interrupted
    out = []
    for sec in range(1, int(np.floor(duration + 1e-9)) + 1):
        k = int(round(sec / ts))
        if k >= planned and complete:  # the final sample of a full run: the last step
            k = planned - 1
        i = int(np.searchsorted(step, k))
        if i >= len(step) or step[i] != k:
            break  # not simulated (diverged or interrupted before)
        out.append({"t": sec, "task_error": np.abs(signed[i]).tolist(),
                    "position_error": float(pos_err[i]),
                    "torque": np.abs(arr["tau"][i]).tolist(),
                    "task_error_signed": signed[i].tolist(), "tau": arr["tau"][i].tolist()})
    return out


def range_warnings(pkg: Package, scenario: Scenario, t: np.ndarray, q: np.ndarray
                   ) -> list[str]:
    """Each joint that left the spec's position limits in a plant without stops: when,
    how far, and what models the stops."""
    u = getattr(scenario.plant, "unmodeled", None)
    if u is not None and u.stops:
        return []  # the stops held them (MuJoCo's constraints or plant.py's, a little softly)
    out = []
    for i, j in enumerate(pkg.manifest["joints"]):
        lim = j.get("position_limits")
        if not lim or not len(t):
            continue
        lo, hi = lim
        past = np.flatnonzero((q[:, i] < lo) | (q[:, i] > hi))
        if len(past):
            worst = float(q[np.argmax(np.maximum(lo - q[:, i], q[:, i] - hi)), i])
            unit = "m" if j["type"] == "prismatic" else "rad"
            out.append(f"joint {j['name']} left its position limits [{lo:g}, {hi:g}] {unit} "
                       f"at t = {float(t[past[0]]):.3g} s (reached {worst:.4g} {unit}): this "
                       "plant has no stops; plant.unmodeled.joint_limits: stops with --plant "
                       "python or --plant mujoco models them")
    return out


def summarise(pkg: Package, scenario: Scenario, log: Log, controller: str, mode: str,
              precision: str, extra: dict | None = None, duration: float | None = None
              ) -> dict:
    """summary.json of a run of ``duration`` s (default: the scenario's). Per-second
    samples are the logged values at t = 1, 2, ... s; means, peak torques and fault
    counts cover every step, also where a long run's log keeps fewer rows."""
    duration = scenario.duration if duration is None else duration
    arr = log.arrays()
    signed = pose_error(pkg.plant, arr["x"], arr["x_d"])
    t, err = arr["t"], np.abs(signed)
    step = log.step if log.step is not None else np.arange(len(t))
    pos, rot = position_axes(pkg.manifest["task"]), orientation_rows(pkg.manifest["task"])
    pos_err = np.linalg.norm(err[:, pos], axis=1) if pos else np.zeros(len(t))
    rot_err = np.linalg.norm(err[:, rot], axis=1) if rot else None  # |log(R R_d^T)|, rad
    ts = scenario.ts
    per_second = _per_second(log, arr, step, signed, pos_err, ts, duration)
    average = {}
    if per_second:
        average = {
            "task_error": np.mean([s["task_error"] for s in per_second], axis=0).tolist(),
            "position_error": float(np.mean([s["position_error"] for s in per_second])),
            "torque": np.mean([s["torque"] for s in per_second], axis=0).tolist(),
        }
    window = (t >= 5.0) & (t <= 10.0)
    # the RMS window of any run: the paper's 5-10 s where the run covers it, else its
    # second half
    w_from, w_to = (5.0, 10.0) if duration >= 10.0 - 1e-9 else (duration / 2, duration)
    own = (t >= w_from - 1e-9) & (t <= w_to + 1e-9)
    stats = log.stats or {}
    last = {"t": float(t[-1]), "q": arr["q"][-1].tolist(), "q_dot": arr["q_dot"][-1].tolist()} \
        if len(t) else None
    summary = {
        "generator": "hil-run",
        "controller": controller,
        "mode": mode,
        "precision": precision,
        "robot": pkg.name,
        # the spec the package was made from: identify refuses a run of another spec
        "spec_sha256": pkg.manifest["spec_sha256"],
        "scenario": scenario.name,
        # absolute: identify --method iv reads the scenario back from wherever it runs
        "scenario_file": str(Path(scenario.path).resolve()),
        # the sensor models the log's *_sensed read through (identify reads q_dot from a
        # velocity sensor only where there was one)
        "sensors": _sensors(scenario),
        "ts": ts,
        "duration": duration,
        "simulated": log.steps * ts,
        "steps": log.steps,
        "logged_rows": len(t),
        "log_stride": log.stride,
        "task": list(pkg.manifest["task"]),
        "joint_types": [j["type"] for j in pkg.manifest["joints"]],
        # what the figures draw against: the circle's plane (trajectory.axes), the
        # controller's torque limits (tau_max; 1e30 for none) and the saturation bit
        "trajectory_axes": list(scenario.trajectory.axes),
        "warnings": [*getattr(scenario, "warnings", []),
                     *range_warnings(pkg, scenario, arr["t"], arr["q"])],
        "torque_limits": [float(v) for v in scenario.configs[controller].tau_max]
        if controller in scenario.configs else None,
        "saturated_bit": _bit(pkg, "SATURATED"),
        "per_second": per_second,
        "windows": windows(per_second) if len(per_second) > TABLE_ROWS else [],
        "average": average,
        "rms_position_error_5_10": float(np.sqrt(np.mean(pos_err[window] ** 2)))
        if window.any() else None,
        "rms_position_error_window": {
            "from": w_from, "to": w_to,
            "value": float(np.sqrt(np.mean(pos_err[own] ** 2))) if own.any() else None},
        # THE mean error (console, summary, tables and claims alike): the mean of the
        # per-second samples at t = 1, 2, ... s, the paper's Table 3 definition
        "mean_position_error": average.get("position_error"),
        "mean_position_error_definition": MEAN_DEFINITION,
        # the same over every control step, for runs shorter than a second or a check
        "mean_position_error_every_step": stats.get("mean_position_error"),
        "final_position_error": float(pos_err[-1]) if len(t) else None,
        # pose tasks: the angle between the tool's orientation and the desired one
        **({"final_orientation_error": float(rot_err[-1]) if len(t) else None,
            "max_orientation_error_last_second": float(rot_err[t >= t[-1] - 1.0].max())
            if len(t) else None} if rot_err is not None else {}),
        "max_torque": stats.get("max_torque"),
        "faults": stats.get("faults", {}),
        "diverged": {"diverged": log.diverged, "time": log.diverged_time,
                     "reason": log.diverged_reason,
                     "last_finite_state": last if log.diverged else None},
        "interrupted": {"interrupted": bool(log.interrupted), "reason": log.interrupted,
                        "exit_code": log.exit_code},
        "final_estimates": {
            "a_d_hat": dict(zip(pkg.a_d_names, arr["a_d_hat"][-1].tolist(), strict=True))
            if len(t) else {},
            "a_k_hat": dict(zip(pkg.a_k_names, arr["a_k_hat"][-1].tolist(), strict=True))
            if len(t) else {},
        },
    }
    summary.update(extra or {})
    return summary
