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
from .sources import read_columns, run_of


@dataclass
class Calibrated:
    names: list[str]
    values: np.ndarray
    std: np.ndarray
    residual_rms: float  # m
    samples: int
    condition: float
    # the share of the residual that smooth functions of the joint angles explain
    # (follows_joints); near 1: a length or offset the fit does not have is off
    structured: float = 0.0
    # per joint, the share the frame after it explains (follows_joints)
    by_joint: np.ndarray | None = None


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
    task = list(pkg.manifest["task"])
    pos = position_axes(task)
    axes = [task[i] for i in pos]
    qs, xs = [], []
    for src in map(Path, sources):
        if src.is_dir():
            _, log = run_of(src, pkg, "calibrate")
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
    share, by_joint = follows_joints(q, r.reshape(len(q), -1))
    return Calibrated(names, a, std, float(np.sqrt(np.mean(r ** 2))), len(q), cond, share,
                      by_joint)


def follows_joints(q: np.ndarray, r: np.ndarray) -> tuple[float, np.ndarray | None]:
    """How much of the position residual r (N, k) is a smooth function of the joint
    angles: the share of its square that a least-squares fit of the cosines and sines
    of the angles a serial chain's frames turn by explains (each run of consecutive
    joints' sum, q_i + ... + q_j, and every pair's sum and difference: a length off by
    d moves the tool by d along a frame that turns with the joints before it), and per
    joint the share the frame after it explains. A tracker's noise is independent
    from pose to pose: its share is about the basis' size over the poses. (0, None)
    for too few poses."""
    N, n = q.shape
    combos = {tuple(range(i, j + 1)): 1 for i in range(n) for j in range(i, n)}
    angles = [q[:, list(c)].sum(axis=1) for c in combos]
    angles += [q[:, i] + s * q[:, j] for i in range(n) for j in range(i + 1, n)
               for s in (1, -1) if not (s == 1 and j == i + 1)]
    B = np.column_stack([np.ones(N)] + [f(a) for a in angles for f in (np.cos, np.sin)])
    if N < 3 * B.shape[1] or not np.any(r):
        return 0.0, None
    total = float(np.sum(r ** 2))

    def explained(basis):
        beta, *_ = np.linalg.lstsq(basis, r, rcond=None)
        return 1.0 - float(np.sum((r - basis @ beta) ** 2)) / total

    # per joint k, the frame after it: the runs that end at k (q_1 + ... + q_k on a
    # planar chain), which a length of link k turns with
    per = np.array([explained(np.column_stack(
        [np.ones(N)] + [f(q[:, i:k + 1].sum(axis=1)) for i in range(k + 1)
                        for f in (np.cos, np.sin)])) for k in range(n)])
    return explained(B), per


STRUCTURED = 0.6  # of the residual's square, explained by the joint angles: a warning
NOISY = 3.0  # residual RMS over the tracker's noise (--noise) past which it is warned


def warnings(pkg: Package, c: Calibrated, noise: float | None = None) -> list[str]:
    """What the fit cannot vouch for: a residual far above the tracker's noise, or
    one that follows the joint angles; each with the likely cause and what to do."""
    out = []
    loud = noise is not None and noise > 0 and c.residual_rms > NOISY * noise
    if c.structured > STRUCTURED or loud:
        why = []
        if loud:
            why.append(f"{c.residual_rms / noise:.3g} times the tracker's noise "
                       f"({1e3 * noise:.3g} mm)")
        if c.structured > STRUCTURED:
            why.append(f"{100 * c.structured:.0f} % of it follows the joint angles")
        hint = ""
        if c.by_joint is not None:
            # the first frame that explains nearly all the best one does: later frames
            # turn with it too
            top = int(np.flatnonzero(c.by_joint >= 0.95 * c.by_joint.max())[0])
            hint = (f"; it turns with the frame after {pkg.joint_names[top]} "
                    f"({100 * c.by_joint[top]:.0f} % of it): a length of that link is "
                    "the likely one")
        out.append(f"the residual ({1e3 * c.residual_rms:.3g} mm RMS) is not the tracker's "
                   f"noise: {' and '.join(why)}. A length not listed as uncertain is off, "
                   f"and the fit pushed its error into {', '.join(c.names)}{hint}; list it "
                   "in the spec's kinematics.uncertain and calibrate again")
    return out


def to_yaml(pkg: Package, c: Calibrated, sources: list[str]) -> str:
    lines = [f"# Uncertain lengths of {pkg.name} calibrated by hil-run calibrate "
             f"({c.samples} poses)", *identified.header(pkg.name, pkg.manifest["spec_sha256"]),
             f"samples: {c.samples}",
             f"condition_number: {c.condition:.6g}", f"residual_rms: {c.residual_rms:.6g}   # m",
             f"residual_follows_joints: {c.structured:.3g}   # of its square; near 1: a "
             "length not listed is off",
             "sources:", *[f"  - {s!r}" for s in sources], "a_k:"]
    for name, v, sd in zip(c.names, c.values, c.std, strict=True):
        lines.append(f"  {name}: {identified.entry(v, sd)}   # m")
    return "\n".join(lines) + "\n"
