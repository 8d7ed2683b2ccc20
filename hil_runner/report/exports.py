"""A run's data for the tools users already have: ``per_second.csv`` (a spreadsheet,
pandas) and ``log.mat`` (MATLAB, Simulink Data Inspector), beside ``log.npz``.

``log.mat`` needs SciPy (``pip install manipgen[mat]``); without it the run says so in
``summary.json`` and on the console instead of failing.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from contract.task import unit


def write_per_second_csv(path: Path, summary: dict) -> None:
    """One row per second: the task errors and the torques, signed and absolute, and the
    position error, each column with its unit."""
    task = summary["task"]
    units = [unit(t) for t in task]
    rows = summary["per_second"]
    n = len(rows[0]["torque"]) if rows else len(summary.get("max_torque") or [])
    err = [f"err_{t}_{u}" for t, u in zip(task, units, strict=True)]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s"] + [f"abs_{c}" for c in err] + ["position_error_m"]
                   + [f"abs_tau{j + 1}_Nm" for j in range(n)] + err
                   + [f"tau{j + 1}_Nm" for j in range(n)])
        for r in rows:
            signed_err = r.get("task_error_signed", [math.nan] * len(task))
            signed_tau = r.get("tau", [math.nan] * n)
            w.writerow([r["t"]] + [f"{v:.9g}" for v in r["task_error"]]
                       + [f"{r['position_error']:.9g}"] + [f"{v:.9g}" for v in r["torque"]]
                       + [f"{v:.9g}" for v in signed_err] + [f"{v:.9g}" for v in signed_tau])


def _joint_units(summary: dict, rate: int) -> list[str]:
    kinds = summary.get("joint_types") or []
    n = len(summary.get("max_torque") or kinds)
    rev = [k != "prismatic" for k in kinds] if kinds else [True] * n
    base = [("rad", "rad/s", "N m") if r else ("m", "m/s", "N") for r in rev]
    return [b[rate] for b in base]


def signals(arrays: dict[str, np.ndarray], summary: dict) -> dict[str, tuple[str, list[str]]]:
    """{signal: (what it is, the unit of each column)} of log.mat's structs."""
    task = summary["task"]
    tu = [unit(t) for t in task]
    rate = [u + "/s" for u in tu]
    acc = [u + "/s^2" for u in tu]
    truth = summary.get("truth", {})
    p, nk = len(truth.get("a_d", [])), len(truth.get("a_k", []))
    n = arrays["q"].shape[1]
    out = {"q": ("joint position", _joint_units(summary, 0)),
           "q_dot": ("joint velocity", _joint_units(summary, 1)),
           "x": ("task coordinates", tu), "x_dot": ("task velocity", rate),
           "x_d": ("desired task coordinates", tu),
           "x_dot_d": ("desired task velocity", rate),
           "x_ddot_d": ("desired task acceleration", acc),
           "tau": ("joint torque (force for a prismatic joint)", _joint_units(summary, 2)),
           "flags": ("controller flags (bits: summary.json faults)", ["-"]),
           "a_d_hat": ("dynamic estimate (base parameters)", ["(unit of a_d_j)"] * p),
           "a_k_hat": ("kinematic estimate", ["m"] * nk),
           "s": ("s = q_dot - q_dot_r", _joint_units(summary, 1)[:n]),
           "dx": ("pose error log(R R_d^T) and x - x_d", tu),
           "q_sensed": ("joint position as the sensors read it", _joint_units(summary, 0)),
           "q_dot_sensed": ("joint velocity as the sensors read it",
                            _joint_units(summary, 1)),
           "tau_sensed": ("joint torque as a torque sensor reads it",
                          _joint_units(summary, 2))}
    return {k: v for k, v in out.items() if k in arrays}


def write_mat(folder: Path, arrays: dict[str, np.ndarray], summary: dict,
              more: Callable[[], dict[str, np.ndarray]] | None = None) -> list[str]:
    """``log.mat``: one struct per signal (``q.time``, ``q.data`` one row per kept step,
    ``q.units`` one per column, ``q.name``), the flags as uint16, plus the truth, Ts and
    the parameter names; returns the files written ([] without SciPy). ``more``: signals
    that only log.mat carries (the reference's rates), computed only when it is written."""
    try:
        from scipy.io import savemat
    except ImportError:
        summary["log_mat"] = "not written: install scipy (pip install manipgen[mat])"
        return []
    if more is not None:
        arrays = {**arrays, **more()}
    t = np.asarray(arrays["t"], dtype=float).reshape(-1, 1)
    data: dict = {}
    for name, (what, units) in signals(arrays, summary).items():
        value = np.asarray(arrays[name])
        if value.ndim == 1:
            value = value.reshape(-1, 1)
        data[name] = {"time": t, "data": value, "name": what,
                      "units": np.array(units or ["-"], dtype=object)}
    truth = summary.get("truth", {})
    data.update({"ts": summary["ts"], "a_d_true": np.asarray(truth.get("a_d", [])),
                 "a_k_true": np.asarray(truth.get("a_k", [])),
                 "a_d_names": np.array(truth.get("a_d_names", []), dtype=object),
                 "a_k_names": np.array(truth.get("a_k_names", []), dtype=object),
                 "task": np.array(summary["task"], dtype=object)})
    savemat(folder / "log.mat", data, do_compression=True, oned_as="column")
    return ["log.mat"]
