"""Kernel benchmark: ns per call of every generated kernel (double and float builds),
and instructions per call from callgrind (machine-independent), for each package.

    python bench/kernels.py --out bench/results/kernels.json [--packages generated/planar3 ...]

ns/call: the kernel is called in a tight C loop (bench/c/bench.c) with random inputs,
about 0.2 s per kernel (at most 1e6 calls). Instructions: callgrind total of N calls
minus that of N/10 calls, divided by 0.9 N, so set-up cancels out.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from harness import instructions, run_json  # noqa: E402

from hil_runner.clib import build_library  # noqa: E402
from hil_runner.package import load_package  # noqa: E402


def bench_package(path: Path, with_callgrind: bool) -> dict:
    pkg = load_package(path)
    out = {"robot": pkg.name, "kernels": {}}
    for precision, stem, real in (("double", "kernels", "8"), ("float", "kernels_float", "4")):
        lib = build_library(pkg, [f"{stem}.c"], f"bench_{precision}", ROOT / "build" / "bench")
        for k in pkg.manifest["kernels"]:
            name = k["name"]
            probe = run_json(["kernel", str(lib), name, "2000", real])
            calls = int(min(1e6, max(2e4, 0.2e9 / max(probe["ns_per_call"], 1.0))))
            res = run_json(["kernel", str(lib), name, str(calls), real])
            entry = out["kernels"].setdefault(name, {"ops": k["ops"]})
            entry[f"ns_{precision}"] = res["ns_per_call"]
            if with_callgrind:
                hi = instructions(["kernel", str(lib), name, "2000", real])
                lo = instructions(["kernel", str(lib), name, "200", real])
                if hi is not None and lo is not None:
                    # calls include 10% warm-up: 2200 vs 220 calls in total
                    entry[f"instructions_{precision}"] = round((hi - lo) / 1980.0, 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "kernels.json")
    ap.add_argument("--packages", nargs="*", type=Path,
                    default=sorted((ROOT / "generated").iterdir()))
    ap.add_argument("--no-callgrind", action="store_true")
    args = ap.parse_args()
    results = {"machine": platform.machine(), "python": platform.python_version(),
               "packages": [bench_package(p, not args.no_callgrind) for p in args.packages
                            if (p / "manifest.json").is_file()]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    for p in results["packages"]:
        for name, e in p["kernels"].items():
            print(f"{name:40s} {e['ns_double']:9.1f} ns (double) {e['ns_float']:9.1f} ns "
                  f"(float)  {e.get('instructions_double', '-')} instr")


if __name__ == "__main__":
    main()
