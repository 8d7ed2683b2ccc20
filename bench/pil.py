"""PIL benchmark: round-trip latency of the wire protocol over a pty, the firmware's own
step time, and the whole run's real-time factor, for the 10 s paper run (RV); then the
fault-rate table: completion rate, retries and wall time of 2 s runs against the rate
(1, 5, 10, 20, 30 %) of each injected fault kind, over several seeds.

    python bench/pil.py --out bench/results/pil.json [--seeds 4]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hil_runner.bind import PlantStep  # noqa: E402
from hil_runner.link import hostfw  # noqa: E402
from hil_runner.link.faults import FaultInjector  # noqa: E402
from hil_runner.link.remote import RemoteController  # noqa: E402
from hil_runner.link.transports import FdTransport, LinkError  # noqa: E402
from hil_runner.loop.pyloop import run  # noqa: E402
from hil_runner.package import load_package  # noqa: E402
from hil_runner.scenario import load_scenario  # noqa: E402

KINDS = ("drop", "corrupt", "duplicate", "reorder", "garbage")
RATES = (0.01, 0.05, 0.10, 0.20, 0.30)


def one(pkg, sc, inject: dict | None, seed: int = 1, duration: float | None = None) -> dict:
    duration = duration or sc.duration
    fw = hostfw.start(pkg, sc.ts)
    try:
        t = FdTransport(fw.fd)
        link = FaultInjector(t, seed=seed, **inject) if inject else t
        remote = RemoteController(pkg, link, timeout=0.02)
        t0 = time.perf_counter()
        try:
            remote.hello()
            remote.configure(sc.configs["rv"])
        except LinkError as exc:
            return {"completed": False, "steps": 0, "error": str(exc),
                    "wall": time.perf_counter() - t0, "runner_counts": dict(remote.counts)}
        log = run(pkg, sc, remote, PlantStep(pkg, sc.ts), duration)
        wall = time.perf_counter() - t0
        planned = int(round(duration / sc.ts))
        out = {"completed": log.steps == planned and not log.interrupted,
               "interrupted": log.interrupted, "real_time_factor": duration / wall,
               "wall": wall, "steps": log.steps, **remote.latency_summary(),
               "runner_counts": dict(remote.counts)}
        if not log.interrupted:
            out["firmware_counts"] = remote.stats()
    finally:
        fw.stop()
    return out


def fault_table(pkg, sc, seeds: int) -> list[dict]:
    rows = []
    for kind in KINDS:
        for rate in RATES:
            runs = [one(pkg, sc, {kind: rate}, seed=s, duration=2.0) for s in range(seeds)]
            rows.append({"kind": kind, "rate": rate, "seeds": seeds,
                         "completion_rate": sum(r["completed"] for r in runs) / seeds,
                         "retries_per_step": sum(r["runner_counts"].get("retries", 0)
                                                 for r in runs) / max(1, sum(r["steps"]
                                                                             for r in runs)),
                         "wall_s_mean": sum(r["wall"] for r in runs) / seeds,
                         "failures": [r.get("interrupted") or r.get("error") for r in runs
                                      if not r["completed"]]})
            print(f"  {kind:9s} {rate:4.0%}: {rows[-1]['completion_rate']:.0%} complete, "
                  f"{rows[-1]['retries_per_step']:.3f} retries/step, "
                  f"{rows[-1]['wall_s_mean']:.2f} s", file=sys.stderr)
    return rows


def markdown(rows: list[dict]) -> str:
    out = ["| fault | rate | completed | retries per step | wall per 2 s run (s) |",
           "|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['kind']} | {r['rate']:.0%} | {r['completion_rate']:.0%} | "
                   f"{r['retries_per_step']:.3f} | {r['wall_s_mean']:.2f} |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "pil.json")
    ap.add_argument("--seeds", type=int, default=4, help="seeds per cell of the fault table")
    args = ap.parse_args()
    pkg = load_package(ROOT / "generated" / "planar3")
    sc = load_scenario(ROOT / "scenarios" / "paper.yaml", pkg)
    results = {"machine": platform.machine(), "python": platform.python_version(),
               "clean": one(pkg, sc, None),
               "faults_1pct": one(pkg, sc, {"drop": 0.01, "corrupt": 0.01, "duplicate": 0.01,
                                            "reorder": 0.01, "garbage": 0.01})}
    results["fault_table"] = fault_table(pkg, sc, args.seeds)
    results["fault_table_md"] = markdown(results["fault_table"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps({k: {kk: results[k][kk] for kk in ("real_time_factor", "round_trip_us")}
                      for k in ("clean", "faults_1pct")}, indent=1))
    print(results["fault_table_md"])


if __name__ == "__main__":
    main()
