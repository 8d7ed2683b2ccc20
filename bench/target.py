"""Target checks: stack use per function (-fstack-usage) and code size of the float
firmware core, kernels and controller, on the 16-bit-int stand-ins (avr-gcc, and clang
for msp430), for every generated package.

    python bench/target.py --out bench/results/target.json

The C28x itself (cl2000) is not available here; avr-gcc -Os is a 16-bit-int, 32-bit
double (COFF-like) model. Sizes are bytes of .text/.data/.bss of each object.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FILES = ["kernels_float.c", "controller_float.c", "firmware/firmware.c", "firmware/protocol.c"]
WARN = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wdouble-promotion", "-Wconversion",
        "-Wfloat-conversion", "-Wsign-conversion", "-Werror"]


def avr(pkg: Path, tmp: Path) -> dict:
    out: dict = {"files": {}}
    for rel in FILES:
        obj = tmp / (Path(rel).stem + ".o")
        subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-Os", "-fstack-usage", *WARN, "-c",
                        str(pkg / rel), "-o", str(obj)], check=True, cwd=tmp)
        su = obj.with_suffix(".su")
        stack = {}
        for line in su.read_text().splitlines():
            where, size, kind = line.rsplit("\t", 2)
            stack[where.rsplit(":", 1)[-1]] = {"bytes": int(size), "kind": kind}
        size = subprocess.run(["avr-size", str(obj)], capture_output=True, text=True,
                              check=True).stdout.splitlines()[1].split()
        worst = max(stack.items(), key=lambda kv: kv[1]["bytes"]) if stack else ("-", {})
        out["files"][rel] = {"text": int(size[0]), "data": int(size[1]), "bss": int(size[2]),
                             "max_stack_function": worst[0],
                             "max_stack_bytes": worst[1].get("bytes", 0),
                             "stack": stack}
    return out


def msp430(pkg: Path) -> dict:
    res = subprocess.run(["clang", "-print-resource-dir"], capture_output=True, text=True)
    inc = ["-isystem", str(ROOT / "tests" / "c" / "include"), "-isystem",
           res.stdout.strip() + "/include"]
    ok = {}
    for rel in FILES:
        proc = subprocess.run(["clang", "--target=msp430", "-ffreestanding", "-nostdinc", *inc,
                               *WARN, "-c", str(pkg / rel), "-o", "/dev/null"],
                              capture_output=True, text=True)
        ok[rel] = proc.returncode == 0
    return {"warning_free": ok}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "target.json")
    args = ap.parse_args()
    results = {}
    for pkg in sorted((ROOT / "generated").iterdir()):
        if not (pkg / "manifest.json").is_file():
            continue
        entry = {}
        if shutil.which("avr-gcc"):
            with tempfile.TemporaryDirectory() as tmp:
                entry["avr_gcc_Os"] = avr(pkg, Path(tmp))
        if shutil.which("clang"):
            entry["clang_msp430"] = msp430(pkg)
        results[pkg.name] = entry
        for rel, f in entry.get("avr_gcc_Os", {}).get("files", {}).items():
            print(f"{pkg.name:8s} {rel:24s} text {f['text']:7d} B  bss {f['bss']:6d} B  max "
                  f"stack {f['max_stack_bytes']:4d} B ({f['max_stack_function']})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
