"""What the identification benchmarks share: their data as a CSV (identify's input) and
the statistics of estimates over noise draws against the Cramér-Rao bound."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_csv(path: Path, t, q, tau) -> Path:
    """t, q1..qn, tau1..taun: a user's CSV, to the last bit."""
    n = q.shape[1]
    head = ["t"] + [f"q{i + 1}" for i in range(n)] + [f"tau{i + 1}" for i in range(n)]
    np.savetxt(path, np.column_stack([t, q, tau]), delimiter=",", header=",".join(head),
               comments="", fmt="%.17g")
    return path


def crb(H: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Each parameter's Cramér-Rao bound, sqrt(diag((W H)^T (W H))^-1), of the stacked
    regressor H whose rows have noise of standard deviation 1 / w."""
    Hw = H * w[:, None]
    return np.sqrt(np.diag(np.linalg.inv(Hw.T @ Hw)))


def crb_correlated(H: np.ndarray, noise: np.ndarray, lags: int = 8) -> np.ndarray:
    """The Cramér-Rao bound of each parameter of the stacked regressor H (one joint's row
    after another per sample) under Gaussian noise whose covariance is measured from
    ``noise`` (draws, samples, joints): per joint, its autocovariance over the draws up
    to ``lags`` samples apart (further it is the estimate's own scatter), as a Toeplitz
    matrix S_j; independent across joints. sqrt(diag((sum_j H_j^T S_j^-1 H_j)^-1))."""
    from scipy.linalg import toeplitz

    draws, m, n = noise.shape
    Hj = H.reshape(m, n, -1)
    info = np.zeros((H.shape[1], H.shape[1]))
    for j in range(n):
        x = noise[:, :, j]
        r = np.zeros(m)
        r[:lags + 1] = [np.mean(x[:, :m - k] * x[:, k:]) for k in range(lags + 1)]
        info += Hj[:, j, :].T @ np.linalg.solve(toeplitz(r), Hj[:, j, :])
    return np.sqrt(np.diag(np.linalg.inv(info)))


def draw_stats(names: list[str], values, truth: np.ndarray, bound: np.ndarray) -> dict:
    """Per parameter over the draws: spread / bound, |bias| / spread, RMS relative error
    (a zero-valued parameter relative to 1); the worst of each, and the issue's targets
    (spread within 1.2 of the bound, bias within one spread)."""
    v = np.array(values)
    spread = v.std(axis=0, ddof=1)
    bias = np.abs(v.mean(axis=0) - truth)
    rel = np.sqrt(np.mean(((v - truth) / np.where(truth == 0, 1, truth)) ** 2, axis=0))
    return {
        "spread_over_bound": dict(zip(names, (spread / bound).round(3).tolist(), strict=True)),
        "bias_over_spread": dict(zip(names, (bias / spread).round(3).tolist(), strict=True)),
        "rms_relative_error": dict(zip(names, rel.tolist(), strict=True)),
        "worst_spread_over_bound": float((spread / bound).max()),
        "median_spread_over_bound": float(np.median(spread / bound)),
        "worst_bias_over_spread": float((bias / spread).max()),
        "meets_1_2x_bound": bool((spread / bound).max() <= 1.2),
        "meets_bias_1_std": bool((bias / spread).max() <= 1.0)}


def chance_over(values, bound: np.ndarray, draws: int, limit: float = 1.2,
                trials: int = 4000, seed: int = 0) -> float:
    """The chance that an estimator exactly at the bound (Gaussian, each parameter's
    spread equal to its bound, correlated across parameters as ``values``' draws are)
    puts some parameter's spread over ``draws`` draws above ``limit`` times its bound:
    how often the spread-within-limit test fails by chance alone."""
    v = np.array(values)
    corr = np.corrcoef(v.T)
    # the draws' correlation, made positive definite against rounding
    w, U = np.linalg.eigh(corr)
    root = U * np.sqrt(np.clip(w, 0.0, None))
    rng = np.random.default_rng(seed)
    fails = 0
    for _ in range(trials):
        g = rng.standard_normal((draws, len(bound))) @ root.T
        fails += bool(g.std(axis=0, ddof=1).max() > limit)
    return fails / trials
