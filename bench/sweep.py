"""Sweep benchmark: runs per second of `hil-run sweep` on 10 s paper-scenario runs, in
one process, in one process per core and through a Dask LocalCluster; and 100 runs of
the PUMA 560 at 1 kHz.

    python bench/sweep.py --out bench/results/sweep.json

Each configuration is the whole command (a fresh `hil-run sweep` process: start-up,
the plan, the runs, the table, the figures), timed from outside, best of two; the
runs alone are timed by the sweep itself (sweep.json). The reference measured in the
same run is the same sweep in one process: ``speedup_over_one_process`` compares the
runs' time (diverged runs stop early, so one full paper run in the C loop,
``single_run_seconds``, is reported beside it, not divided by). Targets (issue 15):
1000 paper runs in under 2 minutes on this machine; the 6-DOF runs are reported, not
targeted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

VARY = ["--vary", "payload=0:0.3", "--vary", "alpha=2:20:log", "--vary", "a_d_scale=0.5:1.5"]


def hil_run() -> list[str]:
    exe = Path(sys.executable).with_name("hil-run")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "hil_runner.cli"]


def sweep(args: list[str], repeats: int = 2) -> dict:
    best = None
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "s"
            t0 = time.perf_counter()
            subprocess.run([*hil_run(), "sweep", *args, "-q", "--out", str(out)], check=True,
                           cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wall = time.perf_counter() - t0
            meta = json.loads((out / "sweep.json").read_text())
        if best is None or wall < best["command_seconds"]:
            best = {"runs": meta["completed"], "command_seconds": round(wall, 3),
                    "runs_seconds": round(meta["wall_time"], 3),
                    "runs_per_second": round(meta["completed"] / wall, 1),
                    "convergence_rate": {c: s["convergence_rate"]
                                         for c, s in meta["rates"].items()}}
    return best


def single_run_seconds(robot: str, scenario: str) -> float:
    """One run in the C loop in this process (libraries built first), best of five."""
    from hil_runner.bind import Controller
    from hil_runner.loop.cloop import load, run_c
    from hil_runner.package import load_package
    from hil_runner.scenario import load_scenario, resolve_scenario

    pkg = load_package(ROOT / "generated" / robot)
    sc = load_scenario(resolve_scenario(scenario), pkg)
    lib, ctrl = load(pkg, "double"), Controller(pkg, "double")
    best = float("inf")
    for _ in range(5):
        ctrl.init(sc.configs["rv"])
        t0 = time.perf_counter()
        run_c(pkg, sc, ctrl, sc.duration, lib=lib)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "sweep.json")
    ap.add_argument("--runs", type=int, default=1000, help="paper runs per configuration")
    args = ap.parse_args()
    cores = len(os.sched_getaffinity(0))
    samples = str(args.runs // 2)  # x 2 controllers
    paper = ["--robot", "generated/planar3", "--scenario", "paper", "--controller", "rv,rvs",
             "--samples", samples, *VARY]
    results: dict = {"machine": platform.machine(), "cores": cores,
                     "python": platform.python_version(), "runs_per_config": args.runs,
                     "run": "paper scenario, 10 s at 5 ms, RV and RVS, payload, alpha and a_d "
                            "estimate varied"}
    ref = single_run_seconds("planar3", "paper")
    results["single_run_seconds"] = round(ref, 5)
    results["paper"] = {"one_process": sweep([*paper, "--workers", "1"]),
                        f"{cores}_processes": sweep([*paper, "--workers", str(cores)])}
    try:
        from distributed import LocalCluster
    except ImportError:
        results["paper"]["dask_local_cluster"] = "skipped: distributed not installed"
    else:
        with LocalCluster(n_workers=cores, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster:
            results["paper"]["dask_local_cluster"] = sweep(
                [*paper, "--scheduler", cluster.scheduler_address])
    one = results["paper"]["one_process"]["runs_seconds"]
    for cfg in results["paper"].values():
        if isinstance(cfg, dict):  # the same sweep in one process is the reference
            cfg["speedup_over_one_process"] = round(one / cfg["runs_seconds"], 2)
    puma = ["--robot", "generated/puma560", "--scenario", "puma560-circle", "--controller",
            "rv,rvs", "--samples", "50", "--vary", "a_k_scale=0.8:1.2", "--vary",
            "K_scale=0.5:2:log"]
    results["puma560_1kHz_100_runs"] = sweep([*puma, "--workers", str(cores)], repeats=1)
    results["puma560_single_run_seconds"] = round(single_run_seconds("puma560",
                                                                     "puma560-circle"), 4)
    best = min(c["command_seconds"] for c in results["paper"].values() if isinstance(c, dict))
    results["targets"] = {"1000_paper_runs_under_120_s": best * 1000 / args.runs < 120,
                          "best_seconds_per_1000_runs": round(best * 1000 / args.runs, 1)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
