"""Kinematic calibration: the uncertain lengths a_k from joint angles and measured tool
positions. The task position is affine in the lengths (docs/controllers.md, "Notation":
x = f(q; a_k), J v = Y_k(q, v) a_k + y_0), so
    x(q) = f(q; 0) + Phi(q) a_k,   Phi(q)[:, i] = f(q; e_i) - f(q; 0),
exactly, and a_k is a linear least-squares fit over the samples' position rows, with
its standard deviations from the residuals. The samples are run folders (their q and
x) or a CSV with columns q1..qn and the task's position coordinates (x, y, z as the
task names them), in m, for example a laser tracker's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contract import identified
from contract.task import position_axes

from ..bind import Kernels
from ..package import Package, RunnerError
from .sources import read_columns


@dataclass
class Calibrated:
    names: list[str]
    values: np.ndarray
    std: np.ndarray
    residual_rms: float  # m
    samples: int
    condition: float


def _from_csv(path: Path, pkg: Package, axes: list[str]) -> tuple[np.ndarray, np.ndarray]:
    joints = [f"q{i + 1}" for i in range(pkg.n)]
    col = read_columns(path, joints + axes)
    return (np.column_stack([col[c] for c in joints]),
            np.column_stack([col[c] for c in axes]))


def load_poses(sources: list[Path], pkg: Package) -> tuple[np.ndarray, np.ndarray]:
    """(q, x) of every source: x the task's position coordinates only. A run folder's q
    is what its encoders read where it had sensor models (q_sensed, as identify reads
    it), else the simulated truth; its x is the simulated tool position (a run logs no
    tracker of its own)."""
    from ..report.output import load_run

    task = list(pkg.manifest["task"])
    pos = position_axes(task)
    axes = [task[i] for i in pos]
    qs, xs = [], []
    for src in map(Path, sources):
        if src.is_dir():
            summary, log = load_run(src)
            if summary.get("robot") != pkg.name:
                raise RunnerError(f"{src} is a run of {summary.get('robot')!r}, not of "
                                  f"{pkg.name!r}")
            q, x = log.get("q_sensed", log["q"]), log["x"][:, pos]
        elif src.is_file():
            q, x = _from_csv(src, pkg, axes)
        else:
            raise RunnerError(f"{src}: no such run folder or CSV file")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(x))):
            raise RunnerError(f"{src}: non-finite values (NaN or Inf): remove those rows")
        qs.append(q)
        xs.append(x)
    return np.concatenate(qs), np.concatenate(xs)


def calibrate(pkg: Package, q: np.ndarray, x: np.ndarray,
              build_dir: Path | None = None) -> Calibrated:
    """a_k by least squares on x - f(q; 0) = Phi(q) a_k (position rows)."""
    names = [e["name"] for e in pkg.manifest["a_k"]]
    nk = len(names)
    if nk == 0:
        raise RunnerError(f"{pkg.name} has no uncertain lengths to calibrate (kinematics."
                          "uncertain in its spec)")
    pos = position_axes(pkg.manifest["task"])
    if len(q) * len(pos) < nk + 1:
        raise RunnerError(f"{len(q)} poses give {len(q) * len(pos)} equations for {nk} "
                          "lengths: measure more poses")
    fk = Kernels(pkg, build_dir)["fk"]
    base = fk(q, np.zeros(nk))[:, pos]
    Phi = np.stack([fk(q, np.eye(nk)[i])[:, pos] - base for i in range(nk)], axis=-1)
    A = Phi.reshape(-1, nk)
    b = (x - base).reshape(-1)
    norms = np.linalg.norm(A, axis=0)
    dead = [names[i] for i in range(nk) if norms[i] <= 1e-9 * max(norms.max(), 1e-300)]
    if dead:
        raise RunnerError(f"the poses do not move the tool along {', '.join(dead)}: measure "
                          "poses where each length changes the tool's position")
    sv = np.linalg.svd(A / norms, compute_uv=False)
    cond = float(sv[0] / sv[-1])
    if sv[-1] < 1e-8 * sv[0]:
        raise RunnerError(f"the poses do not separate the lengths (condition {cond:.3g}): "
                          "measure more varied poses")
    a, *_ = np.linalg.lstsq(A, b, rcond=None)
    r = b - A @ a
    s2 = float(r @ r) / max(1, len(b) - nk)
    std = np.sqrt(np.diag(s2 * np.linalg.inv(A.T @ A)))
    return Calibrated(names, a, std, float(np.sqrt(np.mean(r ** 2))), len(q), cond)


def to_yaml(pkg: Package, c: Calibrated, sources: list[str]) -> str:
    lines = [f"# Uncertain lengths of {pkg.name} calibrated by hil-run calibrate "
             f"({c.samples} poses)", *identified.header(pkg.name, pkg.manifest["spec_sha256"]),
             f"samples: {c.samples}",
             f"condition_number: {c.condition:.6g}", f"residual_rms: {c.residual_rms:.6g}   # m",
             "sources:", *[f"  - {s!r}" for s in sources], "a_k:"]
    for name, v, sd in zip(c.names, c.values, c.std, strict=True):
        lines.append(f"  {name}: {identified.entry(v, sd)}   # m")
    return "\n".join(lines) + "\n"
