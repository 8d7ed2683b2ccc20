"""Kernel benchmark: ns per call of every generated kernel (double and float builds),
and instructions per call from callgrind (machine-independent), for each package.

    python bench/kernels.py --out bench/results/kernels.json [--packages generated/planar3 ...]

ns/call: the kernel is called in a tight C loop (bench/c/bench.c) with random inputs,
about 0.2 s per kernel (at most 1e6 calls). Instructions: callgrind total of N calls
minus that of N/10 calls, divided by 0.9 N, so set-up cancels out; split into the
kernel's own code and libm (sin/cos/sincos/atan2), and compared with the issue's
reference numbers for a native C++ rigid-body library (ratio = reference / ours).

Two builds of the same C: the runner's flags (contract.native, -std=c99 -O2) and the
reference library's, -O3 with AVX2 (and its FMA; -std=c99 turns contraction off, so
-ffp-contract=fast puts it back). The 10x target is judged on the like-for-like
build; the -O2 ratio is reported beside it.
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

from harness import instruction_profile, run_json  # noqa: E402

from hil_runner.bind import build_library  # noqa: E402
from hil_runner.package import load_package  # noqa: E402

# issue 3: a native C++ rigid-body library (-O3, AVX2), instructions per call
REFERENCE = {"planar3": {"mass": 2000, "gravity": 1800, "coriolis": 5600, "regressor_d": 5300},
             "puma560": {"mass": 4700, "coriolis": 11900, "regressor_d": 20400}}
REFERENCE_FLAGS = ["-O3", "-mavx2", "-mfma", "-ffp-contract=fast"]


def _has_avx2_fma() -> bool:
    try:
        flags = Path("/proc/cpuinfo").read_text().split()
    except OSError:
        return False
    return "avx2" in flags and "fma" in flags


# key suffix -> extra flags; without AVX2 the like-for-like build cannot run here
BUILDS = {"": None, **({"_avx2": REFERENCE_FLAGS} if _has_avx2_fma() else {})}


def _instructions(lib: Path, name: str, real: str) -> dict | None:
    hi = instruction_profile(["kernel", str(lib), name, "2000", real])
    lo = instruction_profile(["kernel", str(lib), name, "200", real])
    if hi is None or lo is None:
        return None
    # calls include 10% warm-up: 2200 vs 220 calls in total
    total = (hi["total"] - lo["total"]) / 1980.0
    libm = (hi["libm"] - lo["libm"]) / 1980.0
    return {"": round(total, 1), "_libm": round(libm, 1), "_own": round(total - libm, 1)}


def bench_package(path: Path, with_callgrind: bool) -> dict:
    pkg = load_package(path)
    out = {"robot": pkg.name, "reference_flags": " ".join(REFERENCE_FLAGS), "kernels": {}}
    for precision, stem, real in (("double", "kernels", "8"), ("float", "kernels_float", "4")):
        for suffix, flags in BUILDS.items():
            lib = build_library(pkg, [f"{stem}.c"], f"bench_{precision}{suffix}",
                                ROOT / "build" / "bench", extra_cflags=flags)
            for k in pkg.manifest["kernels"]:
                name = k["name"]
                symbol = k.get("float_name", name) if precision == "float" else name
                probe = run_json(["kernel", str(lib), symbol, "2000", real])
                calls = int(min(1e6, max(2e4, 0.2e9 / max(probe["ns_per_call"], 1.0))))
                res = run_json(["kernel", str(lib), symbol, str(calls), real])
                entry = out["kernels"].setdefault(name, {"ops": k["ops"]})
                entry[f"ns_{precision}{suffix}"] = res["ns_per_call"]
                counts = _instructions(lib, symbol, real) if with_callgrind else None
                for part, value in (counts or {}).items():
                    entry[f"instructions_{precision}{suffix}{part}"] = value
    for kname, ref in REFERENCE.get(pkg.name, {}).items():
        entry = out["kernels"].get(f"{pkg.name}_{kname}")
        if entry and "instructions_double_avx2" in entry:
            entry["reference_instructions"] = ref
            entry["ratio"] = round(ref / entry["instructions_double_avx2"], 2)
            entry["ratio_O2"] = round(ref / entry["instructions_double"], 2)
            entry["target_10x_met"] = entry["ratio"] >= 10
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
            print(f"{name:34s} {e['ns_double']:7.1f} ns double {e['ns_float']:7.1f} ns float "
                  f"| instr -O2 {e.get('instructions_double', '-')}, "
                  f"-O3 avx2 {e.get('instructions_double_avx2', '-')}"
                  + (f" | reference {e['reference_instructions']}: {e['ratio']}x "
                     f"(-O2: {e['ratio_O2']}x)" if "reference_instructions" in e else ""))


if __name__ == "__main__":
    main()
