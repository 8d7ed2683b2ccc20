"""A run's data for the tools users already have: ``per_second.csv`` (a spreadsheet,
pandas) and ``log.mat`` (MATLAB, Simulink Data Inspector), beside ``log.npz``.

``log.mat`` needs SciPy (``pip install manipgen[mat]``); without it the run says so in
``summary.json`` instead of failing.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from contract.task import unit


def write_per_second_csv(path: Path, summary: dict) -> None:
    """One row per second: the task errors, the position error and |tau|, with units."""
    task = summary["task"]
    units = [unit(t) for t in task]
    rows = summary["per_second"]
    n = len(rows[0]["torque"]) if rows else len(summary.get("max_torque") or [])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s"] + [f"abs_err_{t}_{u}" for t, u in zip(task, units, strict=True)]
                   + ["position_error_m"] + [f"abs_tau{j + 1}_Nm" for j in range(n)])
        for r in rows:
            w.writerow([r["t"]] + [f"{v:.9g}" for v in r["task_error"]]
                       + [f"{r['position_error']:.9g}"] + [f"{v:.9g}" for v in r["torque"]])


def write_mat(folder: Path, arrays: dict[str, np.ndarray], summary: dict) -> list[str]:
    """``log.mat`` with every logged array (one row per kept step) plus the truth, Ts and
    the parameter names; returns the files written ([] without SciPy)."""
    try:
        from scipy.io import savemat
    except ImportError:
        summary["log_mat"] = "not written: install scipy (pip install manipgen[mat])"
        return []
    data = {k: np.asarray(v) for k, v in arrays.items()}
    data["flags"] = data["flags"].astype(np.float64)  # MATLAB's bitand takes doubles
    truth = summary.get("truth", {})
    data.update({"ts": summary["ts"], "a_d_true": np.asarray(truth.get("a_d", [])),
                 "a_k_true": np.asarray(truth.get("a_k", [])),
                 "a_d_names": np.array(truth.get("a_d_names", []), dtype=object),
                 "a_k_names": np.array(truth.get("a_k_names", []), dtype=object),
                 "task": np.array(summary["task"], dtype=object)})
    savemat(folder / "log.mat", data, do_compression=True, oned_as="column")
    return ["log.mat"]
