"""The controllers again, in numpy: the oracle the generated C is tested against.

Written from docs/controllers.md, not from controller.c: its model terms come from
plant.py (SymPy's numpy printer, not CasADi), its linear algebra from numpy (solve,
cond, lstsq), its dJ_hat/dt from the definition. Same config, same safety rules.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from contract.manifest import FAULTS, KINDS

from ..scenario import ControllerConfig
from ..task_error import task_error

FAULT = {f.name: f.bit for f in FAULTS}  # the flag codes are the contract's; the maths is ours
RV, RVS, BASELINE = KINDS["rv"], KINDS["rvs"], KINDS["baseline"]


class ReferenceController:
    def __init__(self, plant: ModuleType, cfg: ControllerConfig):
        self.plant, self.cfg = plant, cfg
        self.n, self.m = plant.N, plant.M_TASK
        self.reset()

    def reset(self) -> None:
        self.a_d_hat = np.array(self.cfg.a_d0, float)
        self.a_k_hat = np.array(self.cfg.a_k0, float)
        self.a_d_good = self.a_d_hat.copy()
        self.s = np.zeros(self.n)
        self.q_dot_r = np.zeros(self.n)
        self.q_ddot_r = np.zeros(self.n)
        self.latched = 0
        self.cond = 0.0

    def _J(self, q, a_k):
        return self.plant.jacobian(q, a_k)

    def _pinv(self, J) -> tuple[np.ndarray, int]:
        """J^-1 (or J^T (J J^T)^-1), damped past the singularity bound."""
        cfg = self.cfg
        square = self.m == self.n
        A = J if square else J @ J.T
        bound = cfg.cond_max if square else cfg.cond_max ** 2
        with np.errstate(all="ignore"):
            self.cond = float(np.linalg.cond(A, 1))
        if np.isfinite(self.cond) and self.cond <= bound:
            return (np.linalg.inv(J) if square else J.T @ np.linalg.inv(A)), 0
        damped = J @ J.T + cfg.damping ** 2 * np.eye(self.m)
        return J.T @ np.linalg.inv(damped), FAULT["SINGULAR"]

    def _safe(self, q) -> np.ndarray:
        if self.cfg.safe_mode == 1 and np.all(np.isfinite(q)):
            z = np.zeros(self.n)
            tau = self.plant.regressor_d(q, z, z, z) @ self.a_d_good
            if np.all(np.isfinite(tau)):
                return np.clip(tau, -self.cfg.tau_max, self.cfg.tau_max)
        return np.zeros(self.n)

    def step(self, t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d) -> tuple[np.ndarray, int]:
        cfg, plant = self.cfg, self.plant
        signals = (np.atleast_1d(t), q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d)
        flags = 0 if all(np.all(np.isfinite(s)) for s in signals) else FAULT["INPUT"]
        if (flags | self.latched) & (FAULT["INPUT"] | FAULT["NUMERIC"]):
            flags |= FAULT["SAFE_MODE"]
            self.latched |= flags
            return self._safe(q), flags
        dx, dx_dot = task_error(plant, x, x_dot, x_d, x_dot_d)  # x - x_d, or eqs. P1, P2
        J = self._J(q, self.a_k_hat)
        J_inv, f = self._pinv(J)
        flags |= f
        alpha = cfg.alpha
        J_dot = plant.jacobian_dot(q, q_dot, self.a_k_hat)  # sum_j dJ/dq_j q_dot_j
        if cfg.kind == BASELINE:  # baseline: task PD + gravity, fixed estimates
            z = np.zeros(self.n)
            tau = J.T @ (-cfg.Kp @ dx - cfg.Kd @ dx_dot) + plant.regressor_d(q, z, z, z) \
                @ self.a_d_hat
            a_d_dot, a_k_dot = np.zeros_like(self.a_d_hat), np.zeros_like(self.a_k_hat)
            self.q_dot_r, self.q_ddot_r, self.s = np.zeros(self.n), np.zeros(self.n), q_dot
        else:
            if cfg.kind == RV:
                # RV, eqs. 5, 12 [R], 6
                q_dot_r = J_inv @ (x_dot_d - alpha * dx)
                Y_k = plant.regressor_k(q, q_dot_r)
                a_k_dot = cfg.Gamma_k @ Y_k.T @ (dx + (cfg.beta / alpha) * dx_dot)
            else:
                # RVS, eqs. 14, 16
                v = J_inv @ x_dot_d
                q_dot_r = v - alpha * J.T @ cfg.W @ dx
                a_k_dot = cfg.Gamma_k @ plant.regressor_k(q, q_dot).T @ dx
            # dJ_hat/dt = sum_j dJ/dq_j q_dot_j + J(q; a_k_dot) - J(q; 0)  (J affine in a_k)
            J_hat_dot = J_dot + self._J(q, a_k_dot) - self._J(q, np.zeros_like(a_k_dot))
            if cfg.kind == RV:
                q_ddot_r = J_inv @ (x_ddot_d - alpha * dx_dot - J_hat_dot @ q_dot_r)
            else:
                q_ddot_r = (J_inv @ (x_ddot_d - J_hat_dot @ v) - alpha * J_hat_dot.T @ cfg.W @ dx
                            - alpha * J.T @ cfg.W @ dx_dot)
            s = q_dot - q_dot_r
            Y = plant.regressor_d(q, q_dot, q_dot_r, q_ddot_r)
            tau = -cfg.K @ s + Y @ self.a_d_hat          # eq. 10
            # eq. 11, by conditional integration: a joint the torque limit clips feeds
            # no adaptation (docs/controllers.md, "Saturation")
            s_free = np.where(np.abs(tau) > cfg.tau_max, 0.0, s)
            a_d_dot = -cfg.Gamma_d @ Y.T @ s_free
            self.q_dot_r, self.q_ddot_r, self.s = q_dot_r, q_ddot_r, s
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(a_d_dot))
                and np.all(np.isfinite(a_k_dot))):
            flags |= FAULT["NUMERIC"] | FAULT["SAFE_MODE"]
            self.latched |= flags
            return self._safe(q), flags
        clipped = np.clip(tau, -cfg.tau_max, cfg.tau_max)
        if np.any(clipped != tau):
            flags |= FAULT["SATURATED"]
        self.a_d_hat = self.a_d_hat + cfg.ts * a_d_dot
        self.a_k_hat = self.a_k_hat + cfg.ts * a_k_dot
        if cfg.projection:
            for name, lo, hi in (("a_d_hat", cfg.a_d_min, cfg.a_d_max),
                                 ("a_k_hat", cfg.a_k_min, cfg.a_k_max)):
                val = getattr(self, name)
                box = np.clip(val, lo, hi)
                if np.any(box != val):
                    flags |= FAULT["PROJECTED"]
                setattr(self, name, box)
        self.a_d_good = self.a_d_hat.copy()
        self.latched |= flags
        return clipped, flags

    def snapshot(self) -> np.ndarray:
        return np.concatenate([self.a_d_hat, self.a_k_hat, self.s])

    def read(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name), dtype=float)
