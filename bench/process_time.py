"""What a whole `hil-run sil` process costs, start to exit, on the paper's 10 s run: with
its figures and with --figures none (for scripts and loops), against the bare
interpreter in the same run.

    python bench/process_time.py --out bench/results/process_time.json [--repeats 5]

Targets: under 1.5 s without figures and under 3 s with them. Each variant runs
``--repeats`` times in turn (so a noisy neighbour slows all alike); the medians are
reported, with the simulation's own wall time from summary.json and the interpreter's
start-up, to show where the rest goes.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
from harness import write_result  # noqa: E402

TARGETS = {"none": 1.5, "png": 3.0}


def _timed(cmd: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="JSON file (default: stdout)")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    exe = Path(sys.executable)
    hil_run = [str(exe), "-m", "hil_runner.cli"]
    pkg = str(ROOT / "generated" / "planar3")
    times: dict[str, list[float]] = {"python": [], "import": [], "none": [], "png": []}
    sim = []
    with tempfile.TemporaryDirectory(prefix="proc-time-") as tmp:
        work = Path(tmp)
        # once untimed: the compiled libraries are built and cached (build/ under work)
        subprocess.run([*hil_run, "sil", "--robot", pkg, "--scenario", "paper", "-q",
                        "--figures", "none", "--out", str(work / "warm")], cwd=work,
                       check=True, capture_output=True)
        for k in range(args.repeats):
            times["python"].append(_timed([str(exe), "-c", "pass"], work))
            times["import"].append(_timed([str(exe), "-c", "import hil_runner.cli"], work))
            for fig in ("none", "png"):
                out = work / f"{fig}{k}"
                times[fig].append(_timed([*hil_run, "sil", "--robot", pkg, "--scenario",
                                          "paper", "-q", "--figures", fig, "--out",
                                          str(out)], work))
                if fig == "none":
                    sim.append(json.loads((out / "summary.json").read_text())["wall_time"])
    med = {k: statistics.median(v) for k, v in times.items()}
    doc = {"cores": os.cpu_count(), "repeats": args.repeats,
           "median_s": med, "all_s": times, "simulation_wall_s": statistics.median(sim),
           "targets_s": TARGETS,
           "meets": {k: med[k] < t for k, t in TARGETS.items()},
           "figures_cost_s": med["png"] - med["none"],
           "startup_and_imports_s": med["import"]}
    write_result(doc, args.out)


if __name__ == "__main__":
    main()
