"""SIL benchmark: real-time factor of the 10 s paper run per plant path, controller step
time on the host (double and float), and a C28x cycle estimate per step.

    python bench/sil.py --out bench/results/sil.json

C28x cost model (docs/target.md; documented, not measured): FPU32 add/mul 1 cycle
(pipelined), TMU divide and sqrt 5, sin/cos 4; each arithmetic operation is charged one
more cycle for its load/store (the C28x has no cache, RAM is single-cycle), so
cycles = 2 x sum(ops x cost). The op counts are the emitted C's (manifest.json) for the
kernels a step calls, plus the controller's own linear algebra counted below.
Targets (issue 4): RV step for planar3 under 2% of the 5 ms period at 200 MHz
(20 000 cycles); a 6-DOF RV step within a 1 kHz loop (200 000 cycles).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from harness import instructions, run_json  # noqa: E402

from contract.laws import ADAPTIVE, LAW  # noqa: E402
from hil_runner.bind import Controller, PlantStep, build_library  # noqa: E402
from hil_runner.loop.cloop import load as load_c_loop  # noqa: E402
from hil_runner.loop.cloop import run_c  # noqa: E402
from hil_runner.loop.pyloop import PythonPlant, run  # noqa: E402
from hil_runner.package import load_package  # noqa: E402
from hil_runner.scenario import load_scenario  # noqa: E402

CYCLES = {"add": 1, "mul": 1, "div": 5, "sqrt": 5, "trig": 4}
LOAD_STORE = 2.0
CLOCK_HZ = 200e6


def own_ops(law: str, n: int, m: int, p: int, nk: int) -> dict[str, int]:
    """Arithmetic of controller.c outside the kernels (dense loops, worst case)."""
    gj = m * m * (2 * m)  # Gauss-Jordan on [J | I]: per pivot, m rows x 2m columns
    # trig: cos q and sin q once per step, shared by every kernel (the cs input)
    ops = {"mul": gj + m * m * n, "add": gj + m * m * n + 2 * m * m, "div": 2 * m * m,
           "sqrt": 0, "trig": 2 * n}
    # Gamma_k and Gamma_d diagonal, as every shipped tuning is (the controller's gain_vec)
    matvec = 2 * n * m + m * nk + nk + m * nk + n * n + 2 * n * p + p
    if LAW[law].transpose_feedback:  # eq. 14's J^T W products
        matvec += 3 * m * m + 3 * n * m + 2 * m * n
    ops["mul"] += matvec
    ops["add"] += matvec + 6 * n + 3 * m
    return ops


def cycle_estimate(pkg, law: str) -> dict:
    kernels = {k["name"].split(f"{pkg.name}_", 1)[1]: k["ops"] for k in pkg.manifest["kernels"]}
    total = {op: 0 for op in CYCLES}
    for name, count in LAW[law].kernel_calls.items():
        for op in CYCLES:
            total[op] += count * kernels[name][op]
    mine = own_ops(law, pkg.n, pkg.m, len(pkg.a_d_names), len(pkg.a_k_names))
    for op in CYCLES:
        total[op] += mine[op]
    cycles = LOAD_STORE * sum(total[op] * c for op, c in CYCLES.items())
    return {"ops": total, "cycles": cycles, "us_at_200MHz": cycles / CLOCK_HZ * 1e6}


def step_inputs(pkg, scenario, log) -> np.ndarray:
    """Records [q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d] of a real run."""
    rows = []
    for k in range(log.steps):
        x_d, xd_d, xdd_d = scenario.trajectory(log.t[k])
        rows.append(np.concatenate([log.q[k], log.q_dot[k], log.x[k], log.x_dot[k], x_d, xd_d,
                                    xdd_d]))
    return np.array(rows)


def host_step_time(pkg, scenario, law: str, precision: str, inputs: np.ndarray,
                   callgrind: bool) -> dict:
    ctrl = Controller(pkg, precision)
    # the ctypes struct doubles as the C config: fill it through the binding, dump its bytes
    ctrl.init(scenario.configs[law])
    cfg = ctrl.state.cfg
    stem = "controller" if precision == "double" else "controller_float"
    kern = "kernels" if precision == "double" else "kernels_float"
    lib = build_library(pkg, [f"{stem}.c", f"{kern}.c"], f"ctrl_{precision}")
    real = "8" if precision == "double" else "4"
    env = {"BENCH_N": str(pkg.n), "BENCH_M": str(pkg.m)}
    with tempfile.TemporaryDirectory() as tmp:
        cfg_file, in_file = Path(tmp) / "cfg.bin", Path(tmp) / "in.bin"
        cfg_file.write_bytes(bytes(cfg))
        in_file.write_bytes(inputs.astype(np.float64).tobytes())
        args = ["ctrl", str(lib), ctrl.prefix, str(cfg_file), str(in_file)]
        res = run_json([*args, "50", real], env)
        out = {"ns_per_step": res["ns_per_step"], "steps_timed": res["steps"]}
        if callgrind:
            hi, lo = instructions([*args, "3", real], env), instructions([*args, "1", real], env)
            if hi is not None and lo is not None:
                out["instructions_per_step"] = round((hi - lo) / (2 * len(inputs)), 1)
    return out


def c_loop_rtf(robot: str, scenario_name: str, repeats: int = 10) -> dict:
    """Real-time factor of the closed loop in C (best of ``repeats``), and of the Python
    loop with the compiled plant on the same run (one repeat): their ratio is what the C
    loop buys, measured in the same process."""
    pkg = load_package(ROOT / "generated" / robot)
    sc = load_scenario(ROOT / "scenarios" / f"{scenario_name}.yaml", pkg)
    lib = load_c_loop(pkg, "double")
    out = {"ts": sc.ts, "duration": sc.duration}
    for law in ADAPTIVE:
        ctrl = Controller(pkg, "double")
        best = float("inf")
        for _ in range(repeats):
            ctrl.init(sc.configs[law])
            t0 = time.perf_counter()
            run_c(pkg, sc, ctrl, sc.duration, lib=lib)
            best = min(best, time.perf_counter() - t0)
        ctrl.init(sc.configs[law])
        plant = PlantStep(pkg, sc.ts)
        t0 = time.perf_counter()
        run(pkg, sc, ctrl, plant, sc.duration)
        py = time.perf_counter() - t0
        out[law] = {"c_loop_rtf": round(sc.duration / best, 1),
                    "python_loop_rtf": round(sc.duration / py, 1),
                    "c_over_python": round(py / best, 1)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "sil.json")
    ap.add_argument("--no-callgrind", action="store_true")
    args = ap.parse_args()
    pkg = load_package(ROOT / "generated" / "planar3")
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", pkg)
    results: dict = {"machine": platform.machine(), "python": platform.python_version(),
                     "robot": pkg.name, "scenario": "paper", "duration": scenario.duration,
                     "real_time_factor": {}, "host_step": {}, "c28x_estimate": {},
                     "cost_model": {"cycles": CYCLES, "load_store_factor": LOAD_STORE,
                                    "clock_hz": CLOCK_HZ}}
    logs = {}
    for law in ADAPTIVE:
        for plant_kind in ("c", "python"):
            best = None
            for _ in range(3):  # best of three: the machine is shared
                ctrl = Controller(pkg, "double")
                ctrl.init(scenario.configs[law])
                plant = PlantStep(pkg, scenario.ts) if plant_kind == "c" else \
                    PythonPlant(pkg, scenario.ts)
                t0 = time.perf_counter()
                log = run(pkg, scenario, ctrl, plant, scenario.duration)
                wall = time.perf_counter() - t0
                best = wall if best is None else min(best, wall)
                if plant_kind == "python":
                    break
            logs[law] = log
            results["real_time_factor"][f"{law}_{plant_kind}_plant"] = round(
                scenario.duration / best, 1)
        inputs = step_inputs(pkg, scenario, logs[law])
        for precision in ("double", "float"):
            results["host_step"][f"{law}_{precision}"] = host_step_time(
                pkg, scenario, law, precision, inputs, not args.no_callgrind)
        est = cycle_estimate(pkg, law)
        est["fraction_of_5ms_period"] = est["cycles"] / (CLOCK_HZ * scenario.ts)
        results["c28x_estimate"][f"planar3_{law}"] = est
    puma_dir = ROOT / "generated" / "puma560"
    if (puma_dir / "manifest.json").is_file():
        puma = load_package(puma_dir)
        est = cycle_estimate(puma, "rv")
        est["fraction_of_1ms_period"] = est["cycles"] / (CLOCK_HZ * 1e-3)
        results["c28x_estimate"]["puma560_rv"] = est
    results["c_loop"] = {"planar3_paper_5ms": c_loop_rtf("planar3", "paper")}
    if (ROOT / "generated" / "puma560" / "manifest.json").is_file():
        results["c_loop"]["puma560_circle_1kHz"] = c_loop_rtf("puma560", "puma560-circle")
    cl = results["c_loop"]
    results["targets"] = {
        # issue 15: the closed loop in C
        "planar3_c_loop_ge_2000x": min(cl["planar3_paper_5ms"][k]["c_loop_rtf"]
                                       for k in ADAPTIVE) >= 2000,
        "puma560_1kHz_c_loop_ge_300x": min(cl["puma560_circle_1kHz"][k]["c_loop_rtf"]
                                           for k in ADAPTIVE) >= 300
        if "puma560_circle_1kHz" in cl else None,
        # the same targets as ratios to the Python loop in the same run (the issue's
        # machine ran that loop at about 200x on planar3 and 25-36x on a 6-DOF arm, so
        # 2000x and 300x are about 10x it); a ratio holds on a slower or busier machine
        "c_loop_ge_10x_python_loop": all(
            cl[case][k]["c_over_python"] >= 10 for case in cl for k in ADAPTIVE),
        "rtf_c_plant_ge_200": results["real_time_factor"]["rv_c_plant"] >= 200,
        "planar3_rv_under_2pct_of_5ms": results["c28x_estimate"]["planar3_rv"][
            "fraction_of_5ms_period"] < 0.02,
        "puma560_rv_within_1kHz": results["c28x_estimate"].get("puma560_rv", {}).get(
            "fraction_of_1ms_period", 2) < 1.0,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps({k: results[k] for k in ("real_time_factor", "c_loop", "host_step",
                                              "targets")},
                     indent=1))


if __name__ == "__main__":
    main()
