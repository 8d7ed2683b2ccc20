"""Shared helpers of the benchmarks: build bench/c/bench.c, run it, count instructions;
write a result."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build" / "bench"


def write_result(doc: dict, out: Path | None) -> None:
    """A benchmark's JSON: to ``out`` (its folder made) when given, and to stdout."""
    text = json.dumps(doc, indent=2)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    print(text)


def example_robot_urdf(rel: str) -> Path:
    """A URDF of PyPI's example-robot-data (make venv installs it), by its path under
    robots/; SystemExit saying what to install where it is missing."""
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise SystemExit("this benchmark needs example-robot-data (pip install "
                         "example-robot-data; make venv installs it)") from None
    path = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{rel}")))
    if not path.is_file():
        raise SystemExit(f"example-robot-data has no {rel}")
    return path


def harness() -> Path:
    """The dlopen timing harness, built once (-O2, host compiler)."""
    BUILD.mkdir(parents=True, exist_ok=True)
    exe = BUILD / "bench"
    src = ROOT / "bench" / "c" / "bench.c"
    if not exe.exists() or exe.stat().st_mtime < src.stat().st_mtime:
        subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-o", str(exe), str(src),
                        "-ldl"], check=True)
    return exe


def run_json(args: list[str], env: dict | None = None) -> dict:
    out = subprocess.run([str(harness()), *args], capture_output=True, text=True, check=True,
                         env={**os.environ, **(env or {})})
    return json.loads(out.stdout.strip().splitlines()[-1])


_LIBM = re.compile(r"__(?:sin|cos|sincos|tan|atan|atan2|ieee754|exp|log)\w*|libm\.so")


def instructions(args: list[str], env: dict | None = None) -> int | None:
    """Total instructions of one harness run under callgrind (None without valgrind)."""
    prof = instruction_profile(args, env)
    return None if prof is None else prof["total"]


def instruction_profile(args: list[str], env: dict | None = None) -> dict | None:
    """{"total", "libm"}: instructions of one harness run under callgrind, and the part
    spent in libm (sin, cos, sincos, atan2, ...), from callgrind_annotate's per-function
    table. None without valgrind."""
    if shutil.which("valgrind") is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp}/cg",
                              str(harness()), *args], capture_output=True, text=True,
                             env={**os.environ, **(env or {})})
        m = re.search(r"Collected\s*:\s*(\d+)", out.stderr)
        if not m:
            return None
        table = subprocess.run(["callgrind_annotate", "--threshold=100", f"{tmp}/cg"],
                               capture_output=True, text=True).stdout
        libm = 0
        for line in table.splitlines():
            cost = re.match(r"\s*([\d,]+)\s", line)
            if cost and ":" in line and _LIBM.search(line.split(":", 1)[1]):
                libm += int(cost.group(1).replace(",", ""))
        return {"total": int(m.group(1)), "libm": libm}
