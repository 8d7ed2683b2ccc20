"""Identification against the statistical limit: how close each identified base
parameter's spread over noise draws comes to the Cramér-Rao bound of the same data.

    python bench/identify.py --out bench/results/identify.json [--draws 100] \
        [--robots planar3,puma560]

Data: each arm moves along a multi-sine per joint (three harmonics of 0.25 Hz, random
phases) sampled at 500 Hz for 8 s; the torques are the model's own inverse dynamics
(hil_runner.model, the package's compiled Newton-Euler), plus 1 % Gaussian noise per
joint (of its RMS torque), and q is quantised like a 2^20-count encoder. Each draw is
identified from t, q, tau alone (the identifier filters and differentiates).

The bound: with white torque noise of known sigma_j per joint and the states known
exactly, any unbiased estimator's covariance is at least (H^T S^-1 H)^-1 over every
raw sample (H at the exact states). The identifier filters and decimates, so it sees
less than all of that information: the ratio says how much it loses. The
ratio spread / bound per parameter is reported per method (OLS, WLS), and the anchor:
OLS on the raw samples without filtering or weighting (SymPyBotics' approach), its
error against ours.

Targets (from the issue): every ratio within 1.2 and every bias within one standard
deviation. The filtered regressor's noise is not quite white and the differentiated
accelerations carry the quantisation, so the bound is approached, not met exactly.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT))

from harness import write_result  # noqa: E402
from idstats import crb, draw_stats, write_csv  # noqa: E402

from hil_runner.identify import identify, load_samples  # noqa: E402
from hil_runner.identify.solve import regressor  # noqa: E402
from hil_runner.model import load_model  # noqa: E402
from hil_runner.package import load_package  # noqa: E402

RATE, SECONDS, NOISE, COUNTS, CUTOFF = 500.0, 8.0, 0.01, 2 ** 20, 25.0


def motion(n: int, seed: int):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, SECONDS, 1 / RATE)
    q, qd, qdd = (np.zeros((len(t), n)) for _ in range(3))
    for j in range(n):
        for k, amp in zip((1, 2, 3), (0.7, 0.35, 0.2), strict=True):
            w, ph = 2 * np.pi * 0.25 * k, rng.uniform(0, 2 * np.pi)
            q[:, j] += amp * np.sin(w * t + ph)
            qd[:, j] += amp * w * np.cos(w * t + ph)
            qdd[:, j] -= amp * w * w * np.sin(w * t + ph)
    return t, q, qd, qdd


def bench_robot(robot: str, draws: int, work: Path) -> dict:
    pkg = load_package(ROOT / "generated" / robot)
    m = load_model(pkg.path, work / "build")
    t, q, qd, qdd = motion(pkg.n, 11)
    tau0 = m.inverse_dynamics(q, qd, qdd)
    sigma = NOISE * np.sqrt(np.mean(tau0 ** 2, axis=0))
    quantum = 2 * np.pi / COUNTS
    # the bound: the information of every raw sample (the exact states, the torque
    # noise sigma_j per joint); what any unbiased estimator from these data can reach
    clean = load_samples([write_csv(work / "clean.csv", t, q, tau0)], pkg, CUTOFF)
    H = regressor(pkg, type(clean)(t, q, qd, qdd, tau0, []), work / "build")
    w = np.tile(1.0 / sigma, len(t))
    bound = crb(H, w)
    rng = np.random.default_rng(5)
    est = {"ols": [], "wls": [], "raw_ols": []}
    for _ in range(draws):
        tau = tau0 + rng.normal(0.0, sigma, tau0.shape)
        qm = np.round(q / quantum) * quantum
        s = load_samples([write_csv(work / "d.csv", t, qm, tau)], pkg, CUTOFF)
        for method in ("ols", "wls"):
            est[method].append(identify(pkg, s, method, work / "build").values)
        # the anchor: OLS on the raw samples, the exact q_dot and q_ddot unknown to a user
        # without filters: central differences of the quantised q, no weighting
        qd_raw = np.gradient(qm, t, axis=0)
        qdd_raw = np.gradient(qd_raw, t, axis=0)
        H_a = regressor(pkg, type(clean)(t, qm, qd_raw, qdd_raw, tau, []), work / "build")
        est["raw_ols"].append(np.linalg.lstsq(H_a, tau.reshape(-1), rcond=None)[0])
    truth = m.a_d
    out = {"n": pkg.n, "p": len(truth), "draws": draws, "samples_kept": clean.count,
           "noise_rel": NOISE, "encoder_counts": COUNTS, "cutoff_hz": CUTOFF,
           "rate_hz": RATE, "methods": {}}
    for method, values in est.items():
        out["methods"][method] = draw_stats(pkg.a_d_names, values, truth, bound)
    ours = np.array(list(out["methods"]["wls"]["rms_relative_error"].values()))
    anchor = np.array(list(out["methods"]["raw_ols"]["rms_relative_error"].values()))
    out["anchor_error_over_ours"] = {
        "median": float(np.median(anchor / ours)), "min": float(np.min(anchor / ours))}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--robots", default="planar3,puma560")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-identify-") as tmp:
        doc = {r: bench_robot(r, args.draws, Path(tmp)) for r in args.robots.split(",")}
    write_result(doc, args.out)


if __name__ == "__main__":
    main()
