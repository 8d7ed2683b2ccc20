"""The checks of a loaded scenario against its arm that need the model: the start pose
(inverse kinematics onto x_d(0)) within the joint limits, the torque that holds it
against gravity, the path within reach, and the projection box around the estimates.
Each reports a located problem (load.py runs them after the sections are read)."""

from __future__ import annotations

import math

import numpy as np

from ..package import Package
from ..task_error import pose_error
from .definitions import (
    Circle,
    ScenarioError,
)
from .fourier import Fourier, fourier_limits
from .reader import Reader
from .sections import Initial

PATH_CHECKS = 16  # points of the circle checked to be within reach


def inverse_kinematics(plant, x_target: np.ndarray, q: np.ndarray, iters: int = 100
                        ) -> np.ndarray | None:
    """Newton on f(q; A_K) = x_target from a guess, which picks the branch."""
    with np.errstate(all="ignore"):
        try:
            for _ in range(iters):
                err = pose_error(plant, plant.fk(q), x_target)
                if not np.all(np.isfinite(err)):
                    return None
                if np.linalg.norm(err) < 1e-13:
                    return q
                q = q - np.linalg.lstsq(plant.jacobian(q), err, rcond=None)[0]
            return q if np.linalg.norm(pose_error(plant, plant.fk(q), x_target)) < 1e-9 \
                else None
        except np.linalg.LinAlgError:
            return None


def start_state(r: Reader, plant, traj: Circle, init: Initial) -> tuple[np.ndarray, np.ndarray]:
    """q0 and q_dot0: by inverse kinematics onto x_d(0) and on x_dot_d(0) where asked."""
    x_d0, x_dot_d0, _ = traj(0.0)
    q0, q_dot0 = init.q0, init.q_dot0
    if q0 is None:
        # a Fourier trajectory starts on its own q_d(0), whatever branch q_guess is on
        guess = traj.joints(0.0)[0] if isinstance(traj, Fourier) else init.q_guess
        q0 = inverse_kinematics(plant, x_d0, guess)
        if q0 is None:
            r.error(("initial_state", "q"), f"x_d(0) = {np.round(x_d0, 6).tolist()} is out "
                                            "of reach from q_guess: move the trajectory or "
                                            "give q explicitly")
            raise ScenarioError(r.problems)
    if q_dot0 is None:
        with np.errstate(all="ignore"):
            q_dot0 = np.linalg.lstsq(plant.jacobian(q0), x_dot_d0, rcond=None)[0]
    return q0, q_dot0


def within_limits(r: Reader, pkg: Package, q0: np.ndarray) -> None:
    """q0 inside the spec's joint limits (a start 2 pi away is another pose to the
    limits, and the run would leave them at once)."""
    for i, joint in enumerate(pkg.manifest["joints"]):
        lim = joint.get("position_limits")
        if lim and not lim[0] - 1e-9 <= q0[i] <= lim[1] + 1e-9:
            r.error(("initial_state", "q"), f"q[{i}] = {q0[i]:.6g} is outside joint "
                                            f"{joint['name']}'s limits [{lim[0]:g}, "
                                            f"{lim[1]:g}] (the spec's): start inside them")


def holds_against_gravity(pkg: Package, plant, q0: np.ndarray, tau_max: np.ndarray,
                           payload_delta: float) -> list[str]:
    """Warnings where the start pose cannot be held: gravity's torque alone, G(q0),
    beyond a joint's torque limit (the arm falls at once, and the run would diverge
    without a word why)."""
    out = []
    G = np.asarray(plant.gravity(q0), dtype=float).ravel()
    if payload_delta and hasattr(plant, "payload_gravity"):
        G = G + payload_delta * np.asarray(plant.payload_gravity(q0), dtype=float).ravel()
    for i, joint in enumerate(pkg.manifest["joints"]):
        if np.isfinite(tau_max[i]) and abs(G[i]) > tau_max[i] * (1 + 1e-9):
            out.append(f"initial_state.q: at the start pose gravity alone needs "
                       f"{abs(G[i]):.4g} N m on joint {joint['name']}, over its "
                       f"{tau_max[i]:.4g} N m limit: the arm cannot be held there and will "
                       "fall; start in another pose, or raise the torque limits")
    return out


def path_in_reach(r: Reader, plant, traj: Circle | Fourier, q0: np.ndarray,
                   duration: float, joints: list[dict]) -> None:
    """x_d(t) within reach along the circle (one turn, or the run if shorter), each
    point by inverse kinematics from the last: only x_d(0) is met by the start. A
    Fourier trajectory is in reach by construction; its q_d within the joint limits."""
    if isinstance(traj, Fourier):
        for problem in fourier_limits(traj, joints):
            r.error(("trajectory",), problem)
        return
    if not traj.omega or not traj.radius:
        return
    turn = 2 * math.pi / abs(traj.omega)
    q = q0
    for t in np.linspace(0.0, min(turn, duration), PATH_CHECKS + 1)[1:]:
        x_d = traj(float(t))[0]
        q = inverse_kinematics(plant, x_d, q)
        if q is None:
            r.error(("trajectory",), f"x_d(t = {t:.3g} s) = {np.round(x_d, 6).tolist()} is "
                                     "out of the arm's reach: the circle leaves its "
                                     "workspace (move the center or shrink the radius)")
            return


def box_holds_estimates(r: Reader, configs: dict) -> None:
    """The projection box contains the initial estimates (else the first step clamps
    them and the controller's config is refused)."""
    for cfg in configs.values():
        if not cfg.projection:
            continue
        for key, lo, hi in (("a_d", cfg.a_d_min, cfg.a_d_max), ("a_k", cfg.a_k_min, cfg.a_k_max)):
            start = cfg.a_d0 if key == "a_d" else cfg.a_k0
            out = np.flatnonzero((start < lo) | (start > hi))
            if out.size:
                r.error(("safety", "projection"), f"the box excludes the initial estimate "
                                                  f"{key}[{out[0]}] = {start[out[0]]:.6g} "
                                                  f"(box [{lo[out[0]]:.6g}, {hi[out[0]]:.6g}]):"
                                                  " widen scale_min/scale_max or change "
                                                  f"estimates.{key}")
                return


FAR = 0.1  # K_jj under this share of a joint's friction (its torque per rad/s): warned


def gains_against_friction(pkg: Package, configs: dict, ts: float,
                           auto_k: set[str] | frozenset = frozenset()) -> list[str]:
    """Warnings where a law's K is far under a joint's friction: any error in the
    friction estimate then becomes a velocity error the loop hardly corrects until the
    adaptation has learnt it (a light wrist with 1 N m s/rad of friction and K =
    0.012 drifted 1.2 rad in orientation); said with what the period allows and what
    to do. One warning per joint, naming the laws."""
    from .tuning import FRICTION_TS, joint_friction

    low: dict[int, list[tuple[str, float, float]]] = {}
    for kind, cfg in configs.items():
        K = getattr(cfg, "K", None)
        if K is None or not np.all(np.isfinite(K)):
            continue
        friction = joint_friction(cfg.a_d0, pkg.manifest["a_d"], pkg.n)
        for j in np.flatnonzero(np.diag(K) < FAR * friction):
            low.setdefault(int(j), []).append((kind, float(K[j, j]), float(friction[j])))
    out = []
    for j, rows in sorted(low.items()):
        name = pkg.manifest["joints"][j]["name"]
        laws = ", ".join(f"{k} {v:.3g}" for k, v, _ in rows)
        cap = f"{FRICTION_TS / ts:.3g} 1/s at this ts"
        # K: auto has raised the joint's bandwidth already, as far as the period allows
        fix = (f"a shorter ts (K: auto stops at {cap}; half the period, twice the cap)"
               if all(k in auto_k for k, _, _ in rows) else
               f"give K: auto (it raises a joint's bandwidth for its friction up to {cap}), "
               "or a shorter ts")
        out.append(f"gains: joint {name}'s K ({laws}) is under {FAR:g} of its friction "
                   f"{rows[0][2]:.3g} (viscous plus Coulomb per rad/s, of the initial "
                   "estimates): its velocity follows the friction estimate's error until "
                   "the adaptation has learnt it. Start from identified friction (hil-run "
                   f"identify), or {fix}")
    return out
