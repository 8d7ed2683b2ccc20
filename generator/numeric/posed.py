"""Is the arm well posed for task-space control? Checked numerically on the generated
kernels at random poses before anything is written: a task Jacobian of full row rank
somewhere (else no controller can move the tool in every task coordinate: parallel
joints for a spatial task, zero lengths, one joint for a task in z), and a positive
definite mass matrix somewhere (else the forward dynamics and the RV law's M^-1 do not
exist: massless links, a URDF without inertials). Either fails at every sampled pose
means it fails everywhere that matters."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..robot_model import RobotModel

SAMPLES = 24
RANK_TOL = 1e-9  # of the largest singular value
PD_TOL = 1e-12  # of the largest eigenvalue


def _poses(model: RobotModel, rng: np.random.Generator) -> np.ndarray:
    """Random joint positions inside the spec's limits (+-pi, or +-0.5 m prismatic)."""
    rows = []
    for link in model.spec.links:
        lim = link.limits.position
        lo, hi = lim if lim else ((-np.pi, np.pi) if link.joint == "revolute" else (-0.5, 0.5))
        rows.append(rng.uniform(lo, hi, SAMPLES))
    return np.array(rows).T


def ill_posed(model: RobotModel, fns: dict[str, ca.Function]) -> list[str]:
    """Why the arm cannot be controlled in its task space ([] when it can)."""
    spec = model.spec
    rng = np.random.default_rng(0)
    best_rank, best_eig = 0, -np.inf
    for q in _poses(model, rng):
        cs = np.concatenate([np.cos(q), np.sin(q)])
        J = np.array(fns["jacobian"](q, cs, model.A_K), dtype=float)
        s = np.linalg.svd(J, compute_uv=False)
        best_rank = max(best_rank, int(np.sum(s > RANK_TOL * max(s.max(initial=0.0), 1e-300))))
        M = np.array(fns["mass"](q, cs), dtype=float)
        eig = np.linalg.eigvalsh(0.5 * (M + M.T))
        scale = max(float(np.abs(eig).max(initial=0.0)), 1e-300)
        best_eig = max(best_eig, float(eig.min()) / scale)
    problems = []
    if best_rank < spec.m:
        problems.append(
            f"the task Jacobian J(q) has rank {best_rank} < {spec.m} at all {SAMPLES} sampled "
            f"poses: these joints cannot move the tool in every task coordinate "
            f"({', '.join(spec.task)}); drop a coordinate from task:, or change the joints "
            "(parallel axes, zero lengths)")
    if not best_eig > PD_TOL:
        problems.append(
            f"the mass matrix M(q) is singular at all {SAMPLES} sampled poses: some joint "
            "moves no mass or inertia (a massless link beyond it, a point mass on its axis, "
            "a URDF link without <inertial>); give the links beyond each joint mass and "
            "inertia")
    return problems
