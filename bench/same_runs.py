"""The same runs from two source trees, compared bit for bit: the evidence that a
refactor of the runner changed no number.

    python bench/same_runs.py --base 20d7eb2 [--out bench/results/same_runs.json]

The base revision is unpacked with ``git archive`` into a temporary folder; both trees
run the same commands (SIL paper RV and RVS in the C loop and in the Python loop with
plant.py, float SIL, the PUMA 560 at 1 kHz, PIL with injected faults, a sweep with
sensor noise) through their own ``hil_runner.cli``, each from its own tree, on the
same generated packages. Compared: every array of every ``log.npz`` (dtype, shape and
bits), every ``summary.json`` without its timings (wall time, real-time factor, link
latencies) and the sweep's ``runs.csv`` byte for byte. Exit 0 when all are equal, 1
otherwise, with the first differences printed.
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

# name, hil-run arguments (paths are relative to the tree that runs them)
RUNS = [
    ("sil-rv", ["sil", "--controller", "rv", "--scenario", "scenarios/paper.yaml"]),
    ("sil-rvs", ["sil", "--controller", "rvs", "--scenario", "scenarios/paper.yaml"]),
    ("sil-rv-python", ["sil", "--controller", "rv", "--scenario", "scenarios/paper.yaml",
                       "--loop", "python", "--plant", "python", "--duration", "3"]),
    ("sil-rvs-float", ["sil", "--controller", "rvs", "--scenario", "scenarios/paper.yaml",
                       "--precision", "float"]),
    ("sil-literal", ["sil", "--controller", "rv", "--scenario",
                     "scenarios/paper-literal.yaml", "--duration", "4"]),
    ("sil-puma", ["sil", "--robot", "generated/puma560", "--controller", "rvs",
                  "--scenario", "scenarios/puma560-circle.yaml", "--duration", "2"]),
    ("pil-rv-faults", ["pil", "--controller", "rv", "--scenario", "scenarios/paper.yaml",
                       "--duration", "3", "--inject", "drop=0.01,corrupt=0.01",
                       "--seed", "3"]),
    ("pil-rvs", ["pil", "--controller", "rvs", "--scenario", "scenarios/paper.yaml",
                 "--duration", "2"]),
    ("sweep", ["sweep", "--controller", "rv,rvs", "--scenario", "scenarios/paper.yaml",
               "--vary", "a_d_scale=0.5:1.5", "--vary", "noise_q=0:1e-5", "--samples", "6",
               "--duration", "2", "--workers", "2", "--seed", "4"]),
]
# the link's counters: a retry follows a timeout, so how many there are depends on the
# machine's scheduling (and the injector draws per frame sent), even between two runs of
# one tree; the trajectory does not (the log is compared bit for bit)
TIMINGS = {"runner_counts", "firmware_counts", "injected", "wall_time", "real_time_factor",
           "round_trip_us", "firmware_step_us", "runs_per_second", "executor",
           "firmware_log", "package", "scenario_file", "name", "files", "figures"}


def unpack(rev: str, into: Path) -> Path:
    """The tree of ``rev`` (git archive), its own generated/ packages included."""
    data = subprocess.run(["git", "archive", rev], cwd=ROOT, capture_output=True,
                          check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


def run_tree(tree: Path, out: Path, name: str, args: list[str]) -> tuple[int, str]:
    """One hil-run command of ``tree`` (its own hil_runner first on sys.path)."""
    code = (f"import sys; sys.path.insert(0, {str(tree)!r}); "
            "from hil_runner.cli import main; main()")
    cmd = [sys.executable, "-c", code, *args, "--out", str(out / name), "-q"]
    res = subprocess.run(cmd, cwd=tree, capture_output=True, text=True,
                         env={"PATH": "/usr/bin:/bin", "HOME": str(Path.home()),
                              "MPLBACKEND": "Agg"})
    return res.returncode, res.stderr[-2000:]


def strip(doc):
    if isinstance(doc, dict):
        return {k: strip(v) for k, v in doc.items() if k not in TIMINGS}
    if isinstance(doc, list):
        return [strip(v) for v in doc]
    return doc


def _where(a, b, path: str = "") -> list[str]:
    """The key paths at which two JSON documents differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [w for k in sorted(set(a) | set(b)) for w in
                _where(a.get(k), b.get(k), f"{path}.{k}" if path else k)]
    return [] if a == b else [path or "(document)"]


def compare(a: Path, b: Path) -> list[str]:
    """Differences between two run (or sweep) folders."""
    diffs = []
    if (a / "log.npz").is_file() or (b / "log.npz").is_file():
        with np.load(a / "log.npz") as la, np.load(b / "log.npz") as lb:
            if sorted(la.files) != sorted(lb.files):
                diffs.append(f"log.npz fields {sorted(la.files)} vs {sorted(lb.files)}")
            for k in sorted(set(la.files) & set(lb.files)):
                x, y = la[k], lb[k]
                if x.dtype != y.dtype or x.shape != y.shape or \
                        x.tobytes() != y.tobytes():
                    diffs.append(f"log.npz[{k}] differs ({x.dtype}{x.shape} vs "
                                 f"{y.dtype}{y.shape})")
    for doc in ("summary.json", "sweep.json"):
        if (a / doc).is_file():
            ja, jb = (strip(json.loads((p / doc).read_text())) for p in (a, b))
            if ja != jb:
                diffs.append(f"{doc} differs in {_where(ja, jb)}")
    if (a / "runs.csv").is_file() and \
            (a / "runs.csv").read_bytes() != (b / "runs.csv").read_bytes():
        diffs.append("runs.csv differs")
    return diffs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", required=True, help="git revision to compare with")
    ap.add_argument("--out", type=Path, default=None, help="JSON report")
    ap.add_argument("--against", default=None,
                    help="a second revision instead of this checkout (base against base "
                         "shows what differs between two runs of the same code)")
    ap.add_argument("--only", default="", help="comma-separated run names (default: all)")
    args = ap.parse_args()
    result = {"base": args.base, "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = unpack(args.base, tmp / "base")
        head = unpack(args.against, tmp / "head") if args.against else ROOT
        only = set(filter(None, args.only.split(",")))
        for name, cmd in RUNS:
            if only and name not in only:
                continue
            codes, errs = [], []
            for tree, where in ((base, tmp / "out-base"), (head, tmp / "out-head")):
                code, err = run_tree(tree, where, name, cmd)
                codes.append(code)
                errs.append(err)
            if codes[0] != codes[1] or codes[0] != 0:
                diffs = [f"exit codes {codes}: {errs}"]
            else:
                diffs = compare(tmp / "out-base" / name, tmp / "out-head" / name)
            result["runs"][name] = {"equal": not diffs, "differences": diffs}
            print(f"{name:16s} {'bit for bit' if not diffs else 'DIFFERENT: ' + '; '.join(diffs)}")
    result["all_equal"] = all(r["equal"] for r in result["runs"].values())
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0 if result["all_equal"] else 1


if __name__ == "__main__":
    sys.exit(main())
