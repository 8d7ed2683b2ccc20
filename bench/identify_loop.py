"""Identification in the closed loop, on SIL data: the designed excitation against the
scenario's circle, the spread of the estimates against the Cramér-Rao bound, the
torque predicted on a run not fitted, the adaptive run started from identified
estimates, and the physical consistency of PC-WLS.

    python bench/identify_loop.py --out bench/results/identify_loop.json \
        [--robots planar3,puma560,ur5] [--draws 400] [--seed 3] [--hold puma560]

Per robot (planar3: scenario paper; puma560: puma560-circle; ur5: ur5-pose, its package
generated from example-robot-data's URDF):

1. ``hil-run excite``'s design about the base scenario (5 harmonics of 0.1 Hz, cond),
   checked in SIL with RV: each base parameter's Cramér-Rao bound (relative, unit
   torque noise, over one period) on the circle's motion and on the excitation's, as a
   controller tracks them; target: the worst parameter's bound at least 10x lower.
2. The excitation scenario with sensors (a 2^16-count encoder in the loop, a torque
   sensor's noise of 1 % of each joint's RMS torque), run ``--draws`` times by ``hil-run
   sweep --keep-runs`` (RV, its base's gains, a fresh noise seed per run), at the
   scenario's rate; each kept run identified from what its sensors read, by WLS and IV
   (PC-WLS on the first 100): each parameter's spread against the Cramér-Rao bound of
   the same regressor (the target's bound): H of the run's exact states through
   identify's own filter and decimation, and the noise's covariance as the same filter
   leaves it (each joint's variance, and the correlation of kept samples: measured here
   on 40 draws of the sensor's noise alone; the bound that takes it as white, about 5 %
   lower, is reported beside); against the bound of the exact states at the full rate
   (with the encoder in the loop the controller's quantisation jitter puts information
   above the filter's band there, which no band-limited fit can use); its bias against
   its spread; identify's reported deviations against the spread; the anchor OLS on raw
   central differences (no filter, no weights). The same statistics over the first 100
   draws alone (``first_100``: the sweep's seeds do not depend on the count, so these
   are the draws a 100-draw sweep makes), and the chance that an estimator exactly at
   the bound fails the 1.2x test over 100 draws (``chance_100_draws_fail_at_bound``):
   100 draws measure a spread to about 7 %, and the worst of 22 parameters lands above
   1.2 of the bound by chance alone about one time in twenty (4.5-5 % on the UR5 and the
   PUMA); 400 draws measure it to 3.5 %. About 75 minutes here. The exact states'
   accelerations are the plant's own forward dynamics under the torque it held, where
   tau = H a_true holds exactly: a_true is that fit (the spec's a_d plus any payload the
   scenario adds, ur5-pose's 1.5 kg). The PUMA's excitation holds the dynamic estimates
   (``--hold``: hil-run excite --hold-estimates), the others adapt as their base does.
3. Validation: the first draw's WLS estimate predicts the torque sensor's reading on
   the base circle's SIL run with the same sensors (another seed); the noise floor is
   the error the true parameters make there through the same filter (the encoder's
   quantisation, differentiated twice, costs some joints more than their torque
   noise); target 1.1. The torque noise's share alone is reported beside.
4. Closed loop (RV and RVS): the base scenario started from the identified a_d (its
   file, as a user would) against its own start (0.8 a_d): time until the position
   error stays under 1 mm, and the mean error.
5. PC-WLS on each of the first 100 draws: every link's pseudo-inertia eigenvalues, by
   numpy. (OLS and PC-WLS are in 2.'s statistics beside WLS and IV.)
6. WLS on the first run's samples with the torque noise drawn afresh 1000 times
   (``wls_fresh_draws``): the estimator's spread against the same bound to about 2 %,
   and the worst parameter of each group of 100 of those draws, which shows how far
   above its true ratio the worst of 22 parameters over 100 draws lands by chance.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT))

from harness import write_result  # noqa: E402
from idstats import chance_over, crb, crb_correlated, draw_stats, write_csv  # noqa: E402

from hil_runner.identify import identify, load_samples  # noqa: E402
from hil_runner.identify.consistent import pseudo_inertia, standard_map  # noqa: E402
from hil_runner.identify.excite import design, speed_limits  # noqa: E402
from hil_runner.identify.excite_check import tracked_design  # noqa: E402
from hil_runner.identify.filters import lowpass  # noqa: E402
from hil_runner.identify.samples import Samples  # noqa: E402
from hil_runner.identify.solve import regressor, to_yaml  # noqa: E402
from hil_runner.identify.sources import held_mean  # noqa: E402
from hil_runner.package import RunnerError, load_package  # noqa: E402
from hil_runner.runs import controller as make_controller  # noqa: E402
from hil_runner.runs import run  # noqa: E402
from hil_runner.scenario import load_scenario  # noqa: E402
from hil_runner.scenario.tuning import replace_section  # noqa: E402

BASES = {"planar3": "paper", "puma560": "puma560-circle", "ur5": "ur5-pose"}
# the arms whose excitation holds the dynamic estimates (hil-run excite
# --hold-estimates): under puma560-circle's Gamma_d the PUMA's light wrist flails on the
# long excitation (31 rad/s); planar3's paper gains need the adaptation to track at all
HOLD = "puma560"
COUNTS, TORQUE_NOISE = 2 ** 16, 0.01
# the filters' cutoff: ten times the excitation's highest harmonic (5 harmonics of
# 0.1 Hz); identify's default, a tenth of the sampling rate, is 100 Hz at 1 kHz, where a
# 2^16-count encoder's steps differentiated twice swamp the accelerations
CUTOFF = 5.0
FRESH = 1000  # fresh noise draws on one run's regressor (fresh_draws)
# the sweep's draws, and the count the 1.2x test is also reported over (the first ones:
# the sweep's noise seeds do not depend on how many it draws)
DRAWS, FIRST = 400, 100


def package(robot: str, work: Path):
    """The robot's package: shipped, or for the UR5 generated from example-robot-data's
    URDF as scenarios/ur5-pose.yaml says."""
    if robot != "ur5":
        return load_package(ROOT / "generated" / robot)
    from importlib import metadata

    dist = metadata.distribution("example-robot-data")
    urdf = Path(str(dist.locate_file(
        "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf")))
    from generator.emit.package_files import render_package, write_package
    from generator.robot_model import build_model
    from generator.spec import parse_spec
    from generator.spec.urdf import spec_text

    # scenarios/ur5-pose.yaml's arm: the pose task, two uncertain lengths, a tip payload
    spec = parse_spec(spec_text(urdf, "base_link", "tool0", name="ur5",
                                task=["x", "y", "z", "rx", "ry", "rz"],
                                uncertain=["o2_y", "o3_z"],
                                extra="payload: {mass: 0.5, position: tip}"))
    out = work / "ur5"
    write_package(render_package(build_model(spec), "both"), out)
    return load_package(out)


def sil(pkg, path: Path, kind: str = "rv"):
    sc = load_scenario(path, pkg)
    return sc, run(pkg, sc, make_controller(pkg, sc, kind)).log


def with_sensors(scenario: Path, out: Path, sigma: np.ndarray, seed: int = 0) -> Path:
    """``scenario`` with a COUNTS-count encoder and a torque sensor of noise ``sigma``
    (its plant's other keys, a payload, kept)."""
    import yaml

    data = yaml.safe_load(scenario.read_text())
    data["plant"] = {**(data.get("plant") or {}), "encoder_counts": COUNTS,
                     "noise": {"tau": [float(v) for v in sigma]}, "seed": seed}
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def band_bound(pkg, t, q, tau, sigma: np.ndarray, work: Path, draws: int = 40
               ) -> tuple[np.ndarray, np.ndarray]:
    """The Cramér-Rao bound of the regressor identify fits: the exact states (q, and
    the torque held) through its filter and decimation, and the sensor's noise through
    the same filter, ``draws`` times, for its covariance: each joint's variance and the
    correlation the filter leaves between kept samples (about 0.1 between neighbours at
    identify's decimation, measured here, not taken from identify). Also the bound that
    takes the filtered noise as white, beside it (5 % lower on the UR5)."""
    exact = load_samples([write_csv(work / "exact.csv", t, q, held_mean(tau))], pkg, CUTOFF)
    rng = np.random.default_rng(5)
    noise = np.array([load_samples([write_csv(work / "noise.csv", t, q, held_mean(
        rng.normal(0.0, 1.0, tau.shape) * sigma))], pkg, CUTOFF).tau for _ in range(draws)])
    H = regressor(pkg, exact, work / "build")
    white = crb(H, np.tile(1.0 / noise.reshape(-1, pkg.n).std(axis=0), exact.count))
    return crb_correlated(H, noise), white


def swept(pkg, scenario: Path, draws: int, out: Path, seed: int = 3
          ) -> list[tuple[Path, dict]]:
    """``draws`` SIL runs of ``scenario`` under fresh noise seeds, by ``hil-run sweep
    --keep-runs``: each kept run's folder and its log's arrays."""
    from click.testing import CliRunner

    from hil_runner.cli import main as hil_run

    res = CliRunner().invoke(hil_run, ["sweep", "--robot", str(pkg.path), "--scenario",
                                       str(scenario), "--controller", "rv", "--samples",
                                       str(draws), "--seed", str(seed), "--keep-runs", "-q",
                                       "--out", str(out)])
    if res.exit_code:
        raise RuntimeError(f"the sweep failed ({res.exit_code}): {res.output[-400:]}")
    folders = sorted((out / "runs").iterdir())
    arrays = []
    for f in folders:
        with np.load(f / "log.npz") as log:
            arrays.append({k: log[k] for k in log.files})
    return list(zip(folders, arrays, strict=True))


def fresh_draws(pkg, s0: Samples, tau: np.ndarray, sigma: np.ndarray, bound: np.ndarray,
                work: Path, draws: int = FRESH) -> dict:
    """WLS as identify runs it on one kept run's samples (its regressor: the encoder's
    quantisation as every run of the sweep has it, the motion being the same) with the
    torque sensor's noise drawn afresh ``draws`` times (the exact torque held, plus
    Gaussian noise of the sensor's sigma, through identify's filter and decimation):
    the estimator's spread against the bound known to about 2 % with 1000 draws, apart
    from the chance of 100 draws, whose reach the worst parameter of each group of 100
    of these draws shows."""
    from dataclasses import replace

    src = s0.full[0]
    rng = np.random.default_rng(17)
    base = lowpass(held_mean(tau), src.fs, src.cutoff)[src.keep]
    est = []
    for _ in range(draws):
        e = lowpass(held_mean(rng.normal(0.0, 1.0, tau.shape) * sigma), src.fs,
                    src.cutoff)[src.keep]
        est.append(identify(pkg, replace(s0, tau=base + e), "wls", work / "build").values)
    est = np.array(est)
    ratio = est.std(axis=0, ddof=1) / bound
    groups = est[:draws // 100 * 100].reshape(-1, 100, est.shape[1])
    worst = (groups.std(axis=1, ddof=1) / bound).max(axis=1)
    return {"draws": draws, "spread_over_bound": dict(zip(pkg.a_d_names, ratio.round(3).tolist(),
                                                          strict=True)),
            "worst_spread_over_bound": float(ratio.max()),
            "median_spread_over_bound": float(np.median(ratio)),
            "worst_of_each_100_draws": worst.round(3).tolist()}


def _pc_wls(pkg, s: Samples, work: Path) -> dict:
    """PC-WLS on one draw: its base parameters and each link's least pseudo-inertia
    eigenvalue, by numpy from the standard parameters it returns (not the solver's
    word); or the solver's error, a result to report."""
    try:
        pc = identify(pkg, s, "pc-wls", work / "build")
    except Exception as exc:  # noqa: BLE001
        return {"error": f"{type(exc).__name__}: {exc}"}
    _, names = standard_map(pkg)
    pi = np.array([pc.standard[k] for k in names])
    return {"values": pc.values,
            "eigenvalues": [float(np.linalg.eigvalsh(pseudo_inertia(pi[10 * j:10 * j + 10])
                                                     ).min()) for j in range(pkg.n)]}


def time_to(log, limit: float, rows) -> float:
    err = np.linalg.norm((log.x - log.x_d)[:, rows], axis=1)
    above = np.flatnonzero(err >= limit)
    if not len(above):
        return 0.0
    return math.inf if above[-1] == len(err) - 1 else float(log.t[above[-1] + 1])


def bench_robot(robot: str, draws: int, work: Path, hold: bool, seed: int = 3) -> dict:
    from contract.task import position_axes

    pkg = package(robot, work)
    base_path = ROOT / "scenarios" / f"{BASES[robot]}.yaml"
    base = load_scenario(base_path, pkg)
    out: dict = {"n": pkg.n, "p": len(pkg.a_d_names), "base_scenario": base.name}
    # 1. the excitation
    d = design(pkg, base, 5, 10.0, "cond", 0, 200)
    d, text, tracked = tracked_design(pkg, base, d, "exc", 2, "rv", work / "check.yaml",
                                      hold=hold)
    exc = work / f"{robot}-exc.yaml"
    exc.write_text(text)
    worst_base, worst_exc = d.base.worst, d.realised.worst
    out["excitation"] = {
        "condition_circle": d.base.condition, "condition_excitation": d.realised.condition,
        "worst_bound_circle": worst_base, "worst_bound_excitation": worst_exc,
        "worst_ratio": worst_base / worst_exc, "meets_10x": bool(worst_base >= 10 * worst_exc),
        "unexcited_on_circle": [nm for nm, b in zip(pkg.a_d_names, d.base.bound, strict=True)
                                if not np.isfinite(b)],
        "amplitude_factor": d.shrunk, "rv_mean_error_m": tracked.mean_error,
        "estimates_held": hold,
        "top_speed_over_limit": float(np.max(tracked.top_speed / speed_limits(pkg)))}
    # 2. SIL data with noise, over draws: a sweep of the excitation under fresh noise
    #    seeds, the encoder in the loop and a torque sensor's noise of 1 % of each
    #    joint's RMS torque (of a noise-free run), every run kept and identified on its own
    sc, log = sil(pkg, exc)
    sigma = TORQUE_NOISE * np.sqrt(np.mean(held_mean(log.tau) ** 2, axis=0))
    noisy_sc = with_sensors(exc, work / f"{robot}-exc-noisy.yaml", sigma)
    runs = swept(pkg, noisy_sc, draws, work / f"{robot}-mc", seed)
    t, q, q_dot, tau = (runs[0][1][k] for k in ("t", "q", "q_dot", "tau"))
    # the plant's own acceleration at each logged state under the torque it then held
    # (its forward dynamics, with the scenario's extra payload): there tau_k = H a_true
    # holds exactly, which gives the truth (the spec's a_d unless the scenario adds a
    # payload the spec does not know: ur5-pose's 1.5 kg) and the bound's regressor
    q_ddot = pkg.plant.forward_dynamics(q, q_dot, tau, sc.plant.payload_delta)
    H = regressor(pkg, Samples(t, q, q_dot, q_ddot, tau, []), work / "build")
    truth = np.linalg.lstsq(H, tau.reshape(-1), rcond=None)[0]
    spec = pkg.a_d_values
    bound_full = crb(H, np.tile(1.0 / sigma, len(t)))
    bound, bound_white = band_bound(pkg, t, q, tau, sigma, work)
    est = {"wls": [], "ols": [], "pc_wls": [], "iv": [], "raw_ols": []}
    reported: dict[str, list] = {"wls": [], "iv": []}
    first, fitted, iv_refused, consistent = None, None, None, []
    for k, (folder, arrays) in enumerate(runs):
        # with IV's reference: identify's own, the run's scenario tracked exactly
        s = load_samples([folder], pkg, CUTOFF, reference=True)
        wls = identify(pkg, s, "wls", work / "build")
        est["wls"].append(wls.values)
        reported["wls"].append(wls.std)
        first, fitted = first or s, fitted or wls
        est["ols"].append(identify(pkg, s, "ols", work / "build").values)
        if k < FIRST:  # a convex solve per draw, 2 s on the UR5
            consistent.append(_pc_wls(pkg, s, work))
            if "values" in consistent[-1]:
                est["pc_wls"].append(consistent[-1]["values"])
        try:
            iv = identify(pkg, s, "iv", work / "build")
            est["iv"].append(iv.values)
            reported["iv"].append(iv.std)
        except RunnerError as exc:  # a reference too far from the motion: refused
            iv_refused = str(exc)
        qm, tm = arrays["q_sensed"], held_mean(arrays["tau_sensed"])
        qd_raw = np.gradient(qm, t, axis=0)
        H_a = regressor(pkg, Samples(t, qm, qd_raw, np.gradient(qd_raw, t, axis=0), tm, []),
                        work / "build")
        est["raw_ols"].append(np.linalg.lstsq(H_a, tm.reshape(-1), rcond=None)[0])
    out["sil_noise"] = {"draws": len(runs), "through": "hil-run sweep --keep-runs",
                        "encoder_counts": COUNTS, "torque_noise": TORQUE_NOISE,
                        "torque_sigma": sigma.tolist(),
                        "runs_share_true_motion": all(np.array_equal(a["q"], q)
                                                      for _, a in runs),
                        "rate_hz": 1 / sc.ts, "cutoff_hz": CUTOFF, "methods": {},
                        "payload_delta_kg": sc.plant.payload_delta,
                        "truth_over_spec_max_rel": float(np.max(np.abs(truth - spec) / np.maximum(
                            np.abs(spec), 1e-3 * np.abs(spec).max())))}
    if iv_refused:
        out["sil_noise"]["iv_refused"] = iv_refused
    out["sil_noise"]["wls_fresh_draws"] = fresh_draws(pkg, first, tau, sigma, bound, work)
    ratio = bound / bound_white
    out["sil_noise"]["bound_over_white_noise_bound"] = {"median": float(np.median(ratio)),
                                                        "max": float(ratio.max())}
    # what identify says of its own precision, against what the draws show
    # (WLS: its sandwich under the filter's correlation; IV: the same where its residuals
    # look like the torque's noise, else its delete-a-block jackknife)
    for method, stds in reported.items():
        if stds:
            honest = np.mean(stds, axis=0) / np.array(est[method]).std(axis=0, ddof=1)
            # and how far one run's deviation strays from their mean (IV's jackknife
            # over 20 blocks: about 21 %)
            stray = np.std(stds, axis=0, ddof=1) / np.mean(stds, axis=0)
            out["sil_noise"][f"{method}_reported_std_over_spread"] = {
                "median": float(np.median(honest)), "min": float(honest.min()),
                "max": float(honest.max()), "one_run_scatter_median": float(np.median(stray)),
                "one_run_scatter_max": float(stray.max())}
    for method, values in est.items():
        if not values:
            continue
        stats = draw_stats(pkg.a_d_names, values, truth, bound)
        full = draw_stats(pkg.a_d_names, values, truth, bound_full)
        stats["full_rate_exact_states"] = {k: full[k] for k in (
            "spread_over_bound", "worst_spread_over_bound", "median_spread_over_bound")}
        if len(values) > FIRST:
            first_k = draw_stats(pkg.a_d_names, values[:FIRST], truth, bound)
            stats["first_100"] = {k: first_k[k] for k in (
                "spread_over_bound", "worst_spread_over_bound", "median_spread_over_bound",
                "worst_bias_over_spread", "meets_1_2x_bound", "meets_bias_1_std")}
        stats["chance_100_draws_fail_at_bound"] = chance_over(values, bound, FIRST)
        rel = np.array(list(stats["rms_relative_error"].values()))
        stats["rms_relative_error_all"] = float(np.sqrt(np.mean(rel ** 2)))
        out["sil_noise"]["methods"][method] = stats
    ours = out["sil_noise"]["methods"]["wls"]["rms_relative_error_all"]
    out["sil_noise"]["anchor_raw_ols_error_over_wls"] = \
        out["sil_noise"]["methods"]["raw_ols"]["rms_relative_error_all"] / ours
    # 3. validation: the first draw's WLS estimate predicts the torque sensor's reading
    #    on the base circle run with the same sensors, which was not fitted
    _, clog = sil(pkg, with_sensors(base_path, work / f"{robot}-circle-noisy.yaml", sigma,
                                    seed=99))
    ct, cq = clog.t, clog.sensed["q_sensed"]
    ctau, ctrue = held_mean(clog.sensed["tau_sensed"]), held_mean(clog.tau)
    check = load_samples([write_csv(work / "val.csv", ct, cq, ctau)], pkg, CUTOFF,
                         decimate=1)
    floor = load_samples([write_csv(work / "floor.csv", ct, clog.q, ctau - ctrue)], pkg,
                         CUTOFF, decimate=1).tau  # the filter's output of the noise alone
    H_check = regressor(pkg, check, work / "build")
    rms, truth_rms = (np.sqrt(np.mean(((H_check @ a).reshape(-1, pkg.n) - check.tau) ** 2,
                                      axis=0)) for a in (fitted.values, truth))
    floor_rms = np.sqrt(np.mean(floor ** 2, axis=0))
    # the noise floor is the error the true parameters make on the same data through the
    # same filter: what all of the sensors' noise costs, the encoder's as well as the
    # torque sensor's (on the PUMA's circle the 2^16-count encoder differentiated twice
    # costs joint 1 and wrist3 more than their torque noise: 1.4x and 3.4x it)
    out["validation"] = {"rms_error": rms.tolist(), "noise_floor": truth_rms.tolist(),
                         "ratio": (rms / truth_rms).tolist(),
                         "meets_1_1x": bool(np.all(rms <= 1.1 * truth_rms)),
                         "torque_noise_alone": floor_rms.tolist(),
                         "ratio_to_torque_noise_alone": (rms / floor_rms).tolist()}
    # 4. the closed loop from the identified estimates (the file a user would write)
    ident = work / f"{robot}-id.yaml"
    ident.write_text(to_yaml(pkg, fitted, ["bench"]))
    started = work / f"{robot}-from-id.yaml"
    block = f"estimates:\n  a_d: {{file: {ident}}}\n"
    a_k = "\n".join(ln for ln in base_path.read_text().splitlines()
                    if ln.strip().startswith("a_k:"))
    started.write_text(replace_section(base_path.read_text(), "estimates",
                                       block + (a_k + "\n" if a_k else "")))
    rows = position_axes(pkg.manifest["task"])
    out["closed_loop"] = {}
    for kind in ("rv", "rvs"):
        res = {}
        for label, path in (("spec_0.8x", base_path), ("identified", started)):
            _, lg = sil(pkg, path, kind)
            err = np.linalg.norm((lg.x - lg.x_d)[:, rows], axis=1)
            res[label] = {"time_to_1mm_s": time_to(lg, 1e-3, rows),
                          "mean_error_mm": 1e3 * float(np.mean(err)),
                          "diverged": bool(lg.diverged)}
        out["closed_loop"][kind] = res
    # 5. physical consistency of every draw's PC-WLS result, checked by numpy
    eig = np.array([c["eigenvalues"] for c in consistent if "eigenvalues" in c])
    out["physical_consistency"] = {
        "draws": len(eig), "failed": [c["error"] for c in consistent if "error" in c][:3],
        "min_pseudo_inertia_eigenvalue_per_link": eig.min(axis=0).tolist() if len(eig)
        else [], "all_nonnegative": bool(len(eig) and eig.min() >= -1e-9)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--draws", type=int, default=DRAWS,
                    help="the sweep's noise draws per arm (the first 100 also alone)")
    ap.add_argument("--robots", default="planar3,puma560,ur5")
    ap.add_argument("--seed", type=int, default=3, help="the sweep's seed of the draws")
    ap.add_argument("--hold", default=HOLD,
                    help="the arms whose excitation holds the dynamic estimates")
    args = ap.parse_args()
    doc = {}
    with tempfile.TemporaryDirectory(prefix="bench-identify-loop-") as tmp:
        for r in args.robots.split(","):
            try:
                doc[r] = bench_robot(r, args.draws, Path(tmp), r in args.hold.split(","),
                                     args.seed)
            except Exception as exc:  # noqa: BLE001  (one arm's failure is reported)
                doc[r] = {"error": f"{type(exc).__name__}: {exc}"}
            print(json.dumps({r: doc[r]}, default=str)[:400], file=sys.stderr)
    write_result(doc, args.out)


if __name__ == "__main__":
    main()
