"""Gains in normalised form (``gains: auto``, K: {bandwidth}, alpha: {fraction},
Gamma: {rate}, W: auto) read from a scenario and turned into matrices from the model at
q0 and along x_d(t) (``tuning``; docs/controllers.md, "Gains that carry over")."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from contract.laws import LAW
from contract.task import position_axes

from ..package import Package
from . import tuning
from .definitions import ScenarioError
from .reader import Reader

FORMS = {"K": "bandwidth", "alpha": "fraction", "Gamma_d": "rate", "Gamma_k": "rate",
         "W": None}


def normalised(r: Reader, key: str, value: Any, path: tuple, ts: float,
                kind: str = "rv") -> tuple | None:
    """A gain in normalised form (hil_runner.scenario.tuning), or None for a plain one:
    ``auto`` or {bandwidth: 1/s} for K, {fraction: f} for alpha, {rate: 1/s} for the
    Gamma's, ``auto`` for W."""
    if key not in FORMS:
        return None
    word = FORMS[key]
    if value == "auto":
        auto = {"K": tuning.AUTO_BANDWIDTH, "alpha": LAW[kind].auto_alpha or 1.0,
                "Gamma_d": tuning.AUTO_RATE_D, "Gamma_k": tuning.AUTO_RATE_K, "W": None}
        x = auto[key]
        if key == "K" and math.isfinite(ts):  # no faster than the period allows
            x = min(x, tuning.MAX_BANDWIDTH_TS / ts)
        return (x, path)
    if word is None or not isinstance(value, dict) or set(value) != {word}:
        return None
    upper = {"bandwidth": None, "fraction": 100.0, "rate": 1e3}[word]
    x = r.chk.number(value[word], path + (word,), minimum=0.0, maximum=upper,
                     strict=word != "rate")
    if x is None:
        return (math.nan, path)
    ring = tuning.MAX_BANDWIDTH_TS / ts if math.isfinite(ts) else math.inf
    if word == "bandwidth" and x > ring:  # one message, with the reason, not two
        r.error(path + (word,), f"{x:g} 1/s: a velocity-loop bandwidth above "
                                f"{tuning.MAX_BANDWIDTH_TS} / Ts = {ring:g} 1/s makes the "
                                "discrete loop ring")
        return (math.nan, path)
    return (x, path)


def resolve(r: Reader, pkg: Package, configs: dict, pending: dict, traj, q0: np.ndarray,
            duration: float, ts: float | None = None) -> dict:
    """The normalised gains as matrices, from the model at q0 and along x_d(t); a
    located error where the estimates make that impossible (a singular J or M)."""
    try:
        with np.errstate(all="ignore"):
            return _resolved(r, pkg, configs, pending, traj, q0, duration, ts)
    except np.linalg.LinAlgError as exc:
        problem = f"singular matrix ({exc})"
    except ValueError as exc:
        problem = str(exc)
    first = next((f[1] for forms in pending.values() for f in forms.values()), ("gains",))
    r.error(first, f"the normalised gains cannot be derived at q0 with these estimates: "
                   f"{problem} (a zero or singular estimate?); give the gains as numbers")
    raise ScenarioError(r.problems)


def _resolved(r: Reader, pkg: Package, configs: dict, pending: dict, traj, q0: np.ndarray,
              duration: float, ts: float | None) -> dict:
    plant = pkg.plant
    rows, m = position_axes(pkg.manifest["task"]), pkg.m
    # the nominal motion (64 Newton solves) only where an adaptation gain needs it
    nom = tuning.nominal(plant, traj, q0, duration) if any(
        k in forms for forms in pending.values() for k in ("Gamma_d", "Gamma_k")) else None
    out = dict(configs)
    for kind, forms in pending.items():
        if not forms:
            continue
        cfg = configs[kind]
        M = tuning.mass_matrix(plant, q0, cfg.a_d0)
        if np.linalg.eigvalsh(M).min() <= 0:
            r.error(("estimates", "a_d"), "M(q0) of the initial estimates is not positive "
                                          "definite: K cannot be scaled from it")
            raise ScenarioError(r.problems)
        friction = tuning.joint_friction(cfg.a_d0, pkg.manifest["a_d"], pkg.n)
        K = tuning.k_of(forms["K"][0], M, friction, ts) if "K" in forms else cfg.K
        bandwidth = forms["K"][0] if "K" in forms else \
            float(np.trace(np.linalg.solve(M, K))) / len(q0)
        W = tuning.w_auto(plant, q0, rows, m) if "W" in forms else cfg.W
        alpha = tuning.alpha_of(kind, forms["alpha"][0], bandwidth, plant, q0, cfg.a_k0, W) \
            if "alpha" in forms else cfg.alpha
        change = {"K": K, "W": W, "alpha": alpha}
        if "Gamma_d" in forms:
            change["Gamma_d"] = tuning.gamma_d_of(forms["Gamma_d"][0], plant, nom, K,
                                                  cfg.a_d0, pkg.a_d_kinds)
        if "Gamma_k" in forms:
            change["Gamma_k"] = tuning.gamma_k_of(kind, forms["Gamma_k"][0], plant, nom,
                                                  alpha, cfg.a_k0, W)
        for name, value in change.items():
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{kind} {name} comes out non-finite")
        out[kind] = replace(cfg, **change)
    return out
