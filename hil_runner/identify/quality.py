"""What a fit cannot vouch for, said to the user: parameters the data does not pin down,
a poorly excited motion, validation data the model does not predict, and estimates
whose mass matrix is not positive definite (a scenario started from them fails)."""

from __future__ import annotations

import numpy as np

from ..package import Package

POOR_CONDITION = 1e4  # column-scaled condition of the stacked regressor
BAD_VALIDATION = 0.5  # of a joint's RMS torque
POSES = 16  # random poses the identified mass matrix is checked at
MODEL_ERROR = 3.0  # std_bootstrap over std, median: the residuals are a misfit


def warnings(pkg: Package, result, check=None, rng_seed: int = 0,
             reads: list[str] | None = None) -> list[str]:
    """Each warning a sentence with what to do; none for a fit that holds up. ``reads``:
    each source's signals (samples.filtering's: "sensed", "simulated", "file")."""
    out = []
    if reads and all(r == "simulated" for r in reads):
        out.append("the runs have no sensor models (their exact simulated states): every "
                   "residual is the model's misfit (the period's discretisation, the "
                   "filters), not noise, so the std column is no confidence interval (on "
                   "planar3-excite's run p1 is 10 of its std off); for deviations that mean "
                   "something, give the scenario sensor noise (plant.noise, encoder_counts, "
                   "noise.tau)")
    loose = [(n, v, s) for n, v, s in zip(result.names, result.values, result.std,
                                          strict=True)
             if np.isfinite(s) and s > abs(v) > 0]
    if loose:
        shown = ", ".join(f"{n} = {v:.3g} +- {s:.3g}" for n, v, s in loose[:5])
        more = f" and {len(loose) - 5} more" if len(loose) > 5 else ""
        out.append(f"{len(loose)} parameter(s) have a standard deviation larger than their "
                   f"value ({shown}{more}): the data does not pin them down; excite the "
                   "arm more (hil-run excite) or fit longer runs")
    if result.condition > POOR_CONDITION:
        out.append(f"the motion excites the parameters poorly (condition "
                   f"{result.condition:.3g}, column-scaled): design one with hil-run excite")
    if check is not None:
        bad = [(j["name"], r) for j, r in zip(pkg.manifest["joints"], check.relative,
                                               strict=True) if r > BAD_VALIDATION]
        if bad:
            out.append("the validation data's torque is predicted "
                       + ", ".join(f"{100 * r:.0f} % off on {name}" for name, r in bad)
                       + " (of its RMS torque): the model does not describe these runs "
                       "(friction it lacks, a cutoff above the motion, other data?)")
    boot = getattr(result, "boot", None)
    if boot is not None:
        ok = np.isfinite(boot) & (np.asarray(result.std) > 0)
        ratio = float(np.median(boot[ok] / np.asarray(result.std)[ok])) if ok.any() else 0.0
        if ratio > MODEL_ERROR:
            out.append(f"the spread over time blocks (std_bootstrap) is {ratio:.3g} times the "
                       "model-based deviations (median): the residuals are not the sensors' "
                       "noise but a misfit of the model (friction or offsets it lacks, the "
                       "filter's cutoff, a noise-free simulated run's discretisation): take "
                       "std_bootstrap as the confidence, not std")
    if not _mass_positive(pkg, np.asarray(result.values, float), rng_seed):
        out.append("the identified parameters give a mass matrix that is not positive "
                   "definite at some poses: a scenario started from them is refused; "
                   "identify with --method pc-wls (physically consistent), or give the "
                   "gains as numbers")
    return out


def _mass_positive(pkg: Package, a_d: np.ndarray, seed: int) -> bool:
    """M(q) = Y_d(q, 0, 0, e_j) a_d - Y_d(q, 0, 0, 0) a_d, column by column, positive
    definite at POSES random poses within the joint limits."""
    plant, n = pkg.plant, pkg.n
    rng = np.random.default_rng(seed)
    lo = np.array([(lim or (-np.pi, np.pi))[0] for lim in plant.POSITION_LIMITS], float)
    hi = np.array([(lim or (-np.pi, np.pi))[1] for lim in plant.POSITION_LIMITS], float)
    zero = np.zeros(n)
    for _ in range(POSES):
        q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
        g = plant.regressor_d(q, zero, zero, zero) @ a_d
        M = np.column_stack([plant.regressor_d(q, zero, zero, e) @ a_d - g
                             for e in np.eye(n)])
        with np.errstate(all="ignore"):
            if not np.all(np.isfinite(M)) or np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0:
                return False
    return True
