"""PIL benchmark: round-trip latency of the wire protocol over a pty, the firmware's own
step time, and the whole run's real-time factor, for the 10 s paper run (RV).

    python bench/pil.py --out bench/results/pil.json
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

from hil_runner import hostfw  # noqa: E402
from hil_runner.clib import PlantStep  # noqa: E402
from hil_runner.link import FaultInjector, FdTransport, RemoteController  # noqa: E402
from hil_runner.loop import run  # noqa: E402
from hil_runner.package import load_package  # noqa: E402
from hil_runner.scenario import load_scenario  # noqa: E402


def one(pkg, sc, inject: dict | None) -> dict:
    fw = hostfw.start(pkg, sc.ts)
    try:
        t = FdTransport(fw.fd)
        link = FaultInjector(t, seed=1, **inject) if inject else t
        remote = RemoteController(pkg, link, timeout=0.02)
        remote.hello()
        remote.configure(sc.configs["rv"])
        t0 = time.perf_counter()
        log = run(pkg, sc, remote, PlantStep(pkg), sc.duration)
        wall = time.perf_counter() - t0
        out = {"real_time_factor": sc.duration / wall, "steps": log.steps,
               **remote.latency_summary(), "runner_counts": dict(remote.counts),
               "firmware_counts": remote.stats()}
    finally:
        fw.stop()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "pil.json")
    args = ap.parse_args()
    pkg = load_package(ROOT / "generated" / "planar3")
    sc = load_scenario(ROOT / "scenarios" / "paper.yaml", pkg)
    results = {"machine": platform.machine(), "python": platform.python_version(),
               "clean": one(pkg, sc, None),
               "faults_1pct": one(pkg, sc, {"drop": 0.01, "corrupt": 0.01, "duplicate": 0.01,
                                            "reorder": 0.01, "garbage": 0.01})}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps({k: {kk: results[k][kk] for kk in ("real_time_factor", "round_trip_us")}
                      for k in ("clean", "faults_1pct")}, indent=1))


if __name__ == "__main__":
    main()
