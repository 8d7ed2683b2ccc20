"""Gains in normalised form, turned into matrices from the package's model so that a
scenario written for one arm carries over to another (docs/controllers.md, "Gains that
carry over").

- K: a velocity-loop bandwidth omega_v (1/s): K = omega_v M(q0; a_d_hat(0)).
- alpha: a fraction of omega_v: RV alpha = f omega_v; RVS alpha = f omega_v /
  lambda_max(J J^T W) at q0, so that the outer loop's fastest direction is f times the
  inner loop (each law's auto_alpha in contract/laws.py: 1/3 for RV, 10 for RVS).
- W (RVS): 1/L^2 on position rows, L the arm's reach at q0, 1 on angle rows.
- Gamma_d: a rate rho (1/s). Near convergence s ~ -K^-1 Y_d a_tilde (the velocity loop
  is faster), so a_tilde_dot ~ -Gamma_d Y_d^T K^-1 Y_d a_tilde: parameter j relaxes at
  Gamma_d,jj E_jj, E_jj = E[(Y_d^T K^-1 Y_d)_jj] over the nominal trajectory, whatever
  its unit. Gamma_d,jj = rho / E_jj for the parameters that carry at least SHARE of
  the torque power P = E[tau^T K^-1 tau]; one that carries less (a_j^2 E_jj < SHARE P)
  is slowed in proportion, since driving a barely excited parameter at rho makes the
  paper's arm diverge.
- Gamma_k: a rate rho_k the same way: RV's Delta_x ~ -Y_k a_k_tilde / alpha gives
  Gamma_k,jj = rho_k alpha / E[(Y_k^T Y_k)_jj]; RVS's Delta_x ~ -(alpha J J^T W)^-1 Y_k
  a_k_tilde gives Gamma_k,jj = rho_k / E[(Y_k^T (alpha J J^T W)^-1 Y_k)_jj].

The nominal trajectory is the scenario's x_d(t) followed exactly: q(t) by Newton from
q0, q_dot = J^+ x_dot_d, q_ddot = J^+ (x_ddot_d - J_dot q_dot), on the plant's model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contract.laws import LAW
from contract.located import MIN_MAGNITUDE

from ..task_error import pose_error

AUTO_BANDWIDTH = 20.0  # 1/s: K = 20 M(q0), omega_v Ts = 0.1 at 5 ms
MAX_BANDWIDTH_TS = 0.3  # omega_v Ts above this makes the discrete velocity loop ring
AUTO_RATE_D = 5.0  # 1/s: the parameters that carry the torque relax in ~0.2 s
SHARE = 0.01  # of the torque power: a parameter below it adapts proportionally slower
AUTO_RATE_K = 1.0  # 1/s: lengths in ~1 s
SAMPLES = 64
NOISE = 1e-12  # of a gain's largest entry: below it, the rounding of the products it came from


@dataclass
class Nominal:
    q: np.ndarray  # (N, n)
    q_dot: np.ndarray
    q_ddot: np.ndarray


def nominal(plant, trajectory, q0: np.ndarray, duration: float) -> Nominal:
    """The joint motion that tracks x_d(t) exactly, sampled over one circle (or the
    run, if shorter)."""
    period = 2 * np.pi / abs(trajectory.omega) if trajectory.omega else duration
    times = np.linspace(0.0, min(duration, period), SAMPLES, endpoint=False)
    return Nominal(*tracking_motion(plant, trajectory, q0, times))


def tracking_motion(plant, trajectory, q0: np.ndarray, times: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, q_dot, q_ddot at ``times`` that follow x_d(t) exactly from q0: q by Newton
    from the last sample, q_dot = J^+ x_dot_d, q_ddot = J^+ (x_ddot_d - J_dot q_dot)
    (minimum-norm rates): what a task-space controller makes of a trajectory."""
    qs, qds, qdds = [], [], []
    q = np.array(q0, dtype=float)
    for t in times:
        x_d, xd_d, xdd_d = trajectory(float(t))
        for _ in range(20):
            err = pose_error(plant, plant.fk(q), x_d)
            if np.linalg.norm(err) < 1e-12:
                break
            q = q - np.linalg.lstsq(plant.jacobian(q), err, rcond=None)[0]
        J = plant.jacobian(q)
        q_dot = np.linalg.lstsq(J, xd_d, rcond=None)[0]
        q_ddot = np.linalg.lstsq(J, xdd_d - plant.jacobian_dot(q, q_dot) @ q_dot,
                                 rcond=None)[0]
        qs.append(q.copy())
        qds.append(q_dot)
        qdds.append(q_ddot)
    return np.array(qs), np.array(qds), np.array(qdds)


def mass_matrix(plant, q: np.ndarray, a_d: np.ndarray) -> np.ndarray:
    """M(q; a_d) from the regressor: Y_d(q, 0, 0, e_j) a_d - Y_d(q, 0, 0, 0) a_d."""
    n = len(q)
    z = np.zeros(n)
    g = plant.regressor_d(q, z, z, z) @ a_d
    M = np.column_stack([plant.regressor_d(q, z, z, e) @ a_d - g for e in np.eye(n)])
    return 0.5 * (M + M.T)


FRICTION_FACTOR = 2.0  # K_jj at least this many times a joint's friction...
V_REF = 1.0  # rad/s (m/s): ...its viscous coefficient plus its Coulomb over this speed
FRICTION_TS = 0.15  # the floor's own bandwidth at most this over Ts (half the ringing)


def joint_friction(a_d: np.ndarray, pkg_a_d: list[dict], n: int) -> np.ndarray:
    """Per joint, fv + fc / V_REF (N m s/rad) of the estimates a_d: the torque per unit
    velocity error the friction terms carry (a Coulomb friction's over V_REF)."""
    out = np.zeros(n)
    for e, v in zip(pkg_a_d, a_d, strict=True):
        formula = e["formula"]
        for stem, scale in (("fv_", 1.0), ("fc_", 1.0 / V_REF)):
            if e["kind"] == "friction" and formula.startswith(stem) and \
                    formula[len(stem):].isdigit():
                out[int(formula[len(stem):]) - 1] += abs(float(v)) * scale
    return out


def k_of(bandwidth: float, M: np.ndarray, friction: np.ndarray | None = None,
         ts: float | None = None) -> np.ndarray:
    """K = bandwidth M(q0), each joint's bandwidth raised where its friction would
    dwarf that K: K = S M S with S = diag(sqrt(omega_j)), omega_j = max(bandwidth,
    FRICTION_FACTOR friction_j / M_jj), at most FRICTION_TS / ts (symmetric, positive
    definite). A friction estimate's error dF gives a velocity error dF / (K + fv): a
    light wrist with 1 N m s/rad of friction got K = 0.012 from 20 M(q0) and its
    orientation drifted 1.2 rad."""
    if friction is None or ts is None or not np.any(friction > 0):
        return bandwidth * M
    need = FRICTION_FACTOR * friction / np.maximum(np.diag(M), 1e-300)
    omega = np.minimum(np.maximum(bandwidth, need), max(bandwidth, FRICTION_TS / ts))
    if np.all(omega == bandwidth):
        return bandwidth * M
    S = np.sqrt(omega)
    K = S[:, None] * M * S[None, :]
    return 0.5 * (K + K.T)



def reach(plant, q0: np.ndarray, position_rows: list[int]) -> float:
    """A length scale of the arm: the tool's distance from the base at q0."""
    x = plant.fk(q0)
    return max(float(np.linalg.norm(x[position_rows])), 1e-3) if position_rows else 1.0


def w_auto(plant, q0: np.ndarray, position_rows: list[int], m: int) -> np.ndarray:
    L = reach(plant, q0, position_rows)
    return np.diag([1.0 / L**2 if i in position_rows else 1.0 for i in range(m)])


def alpha_of(law: str, fraction: float, bandwidth: float, plant, q0: np.ndarray,
             a_k: np.ndarray, W: np.ndarray) -> float:
    if LAW[law].transpose_feedback:  # eq. 14's loop runs at alpha lambda(J J^T W)
        return fraction * bandwidth / task_gain(plant, q0, a_k, W).max()
    return fraction * bandwidth


def task_gain(plant, q: np.ndarray, a_k: np.ndarray, W: np.ndarray) -> np.ndarray:
    """The eigenvalues of J J^T W (those of the symmetric W^1/2 J J^T W^1/2): RVS's
    task error decays at alpha times these."""
    J = plant.jacobian(q, a_k)
    w = np.sqrt(np.diag(W)) if np.allclose(W, np.diag(np.diag(W))) else None
    if w is None:
        return np.sort(np.linalg.eigvals(J @ J.T @ W).real)
    return np.linalg.eigvalsh((w[:, None] * (J @ J.T)) * w[None, :])


def _excited(E: np.ndarray) -> np.ndarray:
    """1 / E per parameter; an unexcited one gets the gain of the least excited one
    that is (E below 1e-9 of the largest counts as unexcited)."""
    floor = 1e-9 * float(E.max()) if E.size and E.max() > 0 else 1.0
    good = E > floor
    if not good.any():
        return np.zeros_like(E)
    return 1.0 / np.where(good, E, E[good].min())


def gamma_d_of(rate: float, plant, nom: Nominal, K: np.ndarray, a_d: np.ndarray,
               kinds: list[str]) -> np.ndarray:
    """Gamma_d,jj = rate / max(E_jj, SHARE P / sigma_j^2): every parameter relaxes at
    ``rate`` (E_jj = E[(Y_d^T K^-1 Y_d)_jj]) unless its share of the torque power
    sigma_j^2 E_jj / P is below SHARE, where it goes proportionally slower. sigma_j =
    |a_d_hat_j(0)| (a zero estimate takes the median of its kind's), P = E[tau^T K^-1
    tau] of the nominal torque tau = Y_d a_d_hat(0)."""
    Kinv = np.linalg.inv(K)
    P, E = 0.0, np.zeros(len(a_d))
    for q, qd, qdd in zip(nom.q, nom.q_dot, nom.q_ddot, strict=True):
        Y = plant.regressor_d(q, qd, qd, qdd)
        tau = Y @ a_d
        P += float(tau @ Kinv @ tau)
        E += np.einsum("ij,ik,kj->j", Y, Kinv, Y)
    P, E = P / len(nom.q), E / len(nom.q)
    sigma = np.abs(np.asarray(a_d, dtype=float))
    for kind in set(kinds):
        mine = [j for j, k in enumerate(kinds) if k == kind]
        nonzero = [sigma[j] for j in mine if sigma[j] > 0]
        fill = float(np.median(nonzero)) if nonzero else 0.0
        for j in mine:
            if sigma[j] == 0:
                sigma[j] = fill
    floor = SHARE * P / np.maximum(sigma**2, 1e-300)
    gamma = np.where(np.maximum(E, floor) > 0, rate / np.maximum(E, floor), 0.0)
    return np.diag(gamma)


def gamma_k_of(law: str, rate: float, plant, nom: Nominal, alpha: float, a_k: np.ndarray,
               W: np.ndarray) -> np.ndarray:
    nk = len(a_k)
    if nk == 0:
        return np.zeros((0, 0))
    E = np.zeros(nk)
    for q, qd in zip(nom.q, nom.q_dot, strict=True):
        Yk = plant.regressor_k(q, qd)
        if LAW[law].transpose_feedback:
            J = plant.jacobian(q, a_k)
            E += np.einsum("ij,ik,kj->j", Yk, np.linalg.inv(alpha * J @ J.T @ W), Yk)
        else:
            E += np.einsum("ij,ij->j", Yk, Yk) / alpha
    return np.diag(rate * _excited(E / len(nom.q)))


def _yaml_value(value) -> str:
    """A gain as YAML: a number, the diagonal, or the rows (shortest round-trip). The
    rounding noise of the matrix products a gain came from (entries below 1e-12 of its
    largest, or below what the loader takes for a quantity) is written as 0: the TIAGo
    arm's Gamma_d had a 2.3e-17 that hil-run excite wrote and its own check refused."""
    a = np.array(value, dtype=float)
    if a.size:
        a[(np.abs(a) < NOISE * np.abs(a).max()) | (np.abs(a) < MIN_MAGNITUDE)] = 0.0
    if a.ndim == 0:
        return repr(float(a))
    if a.size == 0:
        return "0.0"
    if np.array_equal(a, np.diag(np.diag(a))):
        return "[" + ", ".join(repr(float(x)) for x in np.diag(a)) + "]"
    return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]"
                           for row in a) + "]"


def gains_block(configs: dict,
                heading: str = "written by hil-run tune from the model (docs/controllers.md)"
                ) -> str:
    """The ``gains:`` section that gives these configs as plain numbers."""
    lines = [f"gains:   # {heading}"]
    for kind, cfg in configs.items():
        lines.append(f"  {kind}:")
        for name in LAW[kind].gains if kind in LAW else ():
            lines.append(f"    {name}: {_yaml_value(getattr(cfg, name))}")
    return "\n".join(lines) + "\n"


def replace_gains(text: str, block: str) -> str:
    """The scenario text with its top-level ``gains:`` section replaced by ``block``."""
    return replace_section(text, "gains", block)


def replace_section(text: str, key: str, block: str) -> str:
    """The scenario text with its top-level ``key:`` section (to the next top-level
    key) replaced by ``block``, or ``block`` appended where there is none; comments,
    blank lines between sections and the other sections stay as they were."""
    lines = text.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if ln.startswith(f"{key}:")), None)
    if start is None:
        return text.rstrip("\n") + "\n\n" + block
    end = next((i for i in range(start + 1, len(lines))
                if lines[i][:1].isalpha() and ":" in lines[i]), len(lines))
    # what follows the section's last indented line (blank lines, a column-0 comment
    # on the next key) is the next section's
    last = max([start] + [i for i in range(start + 1, end) if lines[i][:1] in (" ", "\t")])
    return "".join(lines[:start]) + block + "".join(lines[last + 1:])
