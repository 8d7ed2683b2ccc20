"""libFuzzer on the firmware's receive path (COBS, CRC, parse, dispatch, controller step),
with AddressSanitizer and UndefinedBehaviorSanitizer, seeded with valid frames.

    python -m hil_runner.link.fuzz generated/planar3 --seconds 300

Prints and returns {"runs", "crashes", "seconds"}; exit 1 if libFuzzer found a crash
(the reproducer is left in the build folder and named in the message).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError, load_package
from . import protocol as wire

SOURCES = ["firmware/firmware.c", "firmware/protocol.c", "firmware/fuzz_receive.c",
           "controller_float.c", "kernels_float.c"]


def build(pkg: Package, out: Path) -> Path:
    if shutil.which("clang") is None:
        raise RunnerError("clang is missing: run `make toolchains` (installs clang and the "
                          "libFuzzer runtime)")
    out.mkdir(parents=True, exist_ok=True)
    exe = out / "fuzz_receive"
    cmd = ["clang", "-std=c99", "-g", "-O1", "-fsanitize=fuzzer,address,undefined",
           "-fno-sanitize-recover=all", "-o", str(exe), *[str(pkg.path / s) for s in SOURCES],
           "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RunnerError(f"building the fuzz target failed:\n{proc.stderr[-2000:]}")
    return exe


def seed_corpus(pkg: Package, corpus: Path) -> int:
    """Valid frames of every kind, alone and in sessions, so the fuzzer starts past CRC."""
    corpus.mkdir(parents=True, exist_ok=True)
    n, m = pkg.n, pkg.m
    fields = pkg.manifest["controller"]["config_fields"]
    rng = np.random.default_rng(0)
    config = b""
    for f in fields:
        if f["ctype"] == "int32_t":
            config += (1 if f["name"] == "safe_mode" else 0).to_bytes(4, "little")
        else:
            config += wire.pack_f32(rng.uniform(0.5, 2.0, f["count"]))
    meas = wire.pack_f32(rng.uniform(-1, 1, 1 + 2 * n + 5 * m))
    frames = {
        "hello": wire.encode(wire.TYPES["HELLO"], 1),
        "config": b"".join(wire.encode(wire.TYPES["CONFIG"], 2 + k, piece) for k, piece in
                           enumerate(wire.config_frames(
                               config, pkg.manifest["protocol"]["config_piece_words"]))),
        "measure": wire.encode(wire.TYPES["MEASUREMENT"], 3, meas),
        "stats": wire.encode(wire.TYPES["STATS"], 4),
        "reset": wire.encode(wire.TYPES["RESET"], 5),
        # LINK: telemetry every 3rd step, on-target circle in axes 0, 1
        "link": wire.encode(wire.TYPES["LINK"], 6, (3).to_bytes(4, "little")
                            + (1).to_bytes(4, "little")
                            + (0).to_bytes(4, "little") + (1).to_bytes(4, "little")
                            + wire.pack_f32([0.1, 0.2, 0.01, 3.14] + [0.5] * m)),
    }
    session = frames["hello"] + frames["config"] + b"".join(
        wire.encode(wire.TYPES["MEASUREMENT"], 3 + k, meas) for k in range(4)) + frames["stats"]
    frames["session"] = session
    short = wire.pack_f32(rng.uniform(-1, 1, 1 + 2 * n + 2 * m))
    frames["session_link"] = frames["hello"] + frames["config"] + frames["link"] + b"".join(
        wire.encode(wire.TYPES["MEASUREMENT"], 7 + k, short) for k in range(4))
    for name, data in frames.items():
        (corpus / name).write_bytes(data)
    return len(frames)


def fuzz(pkg: Package, seconds: float, out: Path, runs: int | None = None) -> dict:
    """libFuzzer for ``seconds``, or for exactly ``runs`` inputs when given (a count,
    not a time, is what a test on a busy machine can rely on)."""
    exe = build(pkg, out)
    corpus = out / "corpus"
    seed_corpus(pkg, corpus)
    bound = [f"-runs={runs}"] if runs is not None else \
        [f"-max_total_time={int(max(1, seconds))}"]
    proc = subprocess.run([str(exe), *bound, "-max_len=4096", "-print_final_stats=1",
                           f"-artifact_prefix={out}/", str(corpus)],
                          capture_output=True, text=True,
                          timeout=None if runs is not None else seconds + 120)
    log = proc.stderr
    done = re.findall(r"Done (\d+) runs", log) or re.findall(r"stat::number_of_executed_units:"
                                                             r"\s*(\d+)", log)
    crashes = sorted(str(p) for p in out.glob("crash-*")) + sorted(
        str(p) for p in out.glob("leak-*"))
    result = {"robot": pkg.name, "seconds": seconds, "runs": int(done[-1]) if done else 0,
              "crashes": crashes, "exit_code": proc.returncode}
    if proc.returncode != 0 and not crashes:
        result["log_tail"] = log[-1500:]
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("package", type=Path)
    ap.add_argument("--seconds", type=float, default=300)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    try:
        pkg = load_package(args.package)
        result = fuzz(pkg, args.seconds, args.out or Path("build") / "fuzz" / pkg.name)
    except RunnerError as exc:
        print(f"fuzz: {exc}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps(result, indent=1))
    if result["crashes"] or result["exit_code"] != 0:
        print(f"fuzz: libFuzzer reported a failure; reproducers: {result['crashes']}",
              file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
