"""The model API's throughput and per-call cost against Pinocchio's Python bindings, in
the same run on the same arm (the UR5 and the Panda of example-robot-data, codegen'd
from their URDFs).

    python bench/model_api.py --out bench/results/model_api.json [--states 100000]

- batch: N random states through ``m.mass(Q)`` and ``m.inverse_dynamics(Q, QD, QDD)``,
  one call each (over the machine's cores), against ``pin.crba`` and ``pin.rnea`` in a
  Python loop over the same states (what a Pinocchio user writes), the sides
  alternating over 7 rounds; the speedup is the median of the rounds' ratios (their
  range beside it); target: at least 20x Pinocchio's throughput;
- the same batch written into the last call's result arrays (``out=``), beside the
  fresh call, which is what the target is judged on: a fresh (N, 7, 7) float64 result
  is 39 MB, past glibc malloc's 32 MiB mmap threshold, and page-faulting it in cost
  about 4 ms a call here (40 ns a state) until the model kept such buffers for the
  next call (bind/recycle.py); the two now time alike;
- one state: the cost of one call of each (``m.mass(q)`` against ``pin.crba(model,
  data, q)``), median of repeated timings; target: within 3x of Pinocchio's.

Ratios are of timings taken in the same process, minutes apart at most, so a slow or
loaded machine moves both sides. The agreement of the two sides is checked on the way
(the results of a benchmark that computes something else would mean nothing).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT))

from click.testing import CliRunner  # noqa: E402
from harness import write_result  # noqa: E402

from generator.cli import main as codegen  # noqa: E402
from generator.spec.urdf import chain, read_urdf  # noqa: E402
from hil_runner.model import load_model  # noqa: E402

ARMS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
        "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp")}
BATCH_TARGET, CALL_TARGET = 20.0, 3.0


def _best(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _batch_rounds(sides: dict, rounds: int = 7) -> dict[str, list[float]]:
    """Seconds of each side's batch per round, the sides timed one after another in
    every round (ours, being short, best of 3 within it): a ratio of one round's times
    is of the same minute of a noisy machine."""
    times: dict[str, list[float]] = {k: [] for k in sides}
    for _ in range(rounds):
        for k, fn in sides.items():
            times[k].append(_best(fn, 1 if k.startswith("pinocchio") else 3))
    return times


def _per_call(ours, theirs, calls: int = 20000, rounds: int = 9) -> tuple[float, float]:
    """Seconds per call of each, timed in alternating rounds (a noisy neighbour slows
    both alike); the medians over the rounds."""
    out: tuple[list[float], list[float]] = ([], [])
    for _ in range(rounds):
        for fn, times in ((ours, out[0]), (theirs, out[1])):
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            times.append((time.perf_counter() - t0) / calls)
    return statistics.median(out[0]), statistics.median(out[1])


def bench_arm(name: str, states: int, work: Path) -> dict:
    import pinocchio as pin

    rel, base, tip = ARMS[name]
    dist = metadata.distribution("example-robot-data")
    path = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{rel}")))
    out = work / name
    res = CliRunner().invoke(codegen, [str(path), "--base", base, "--tip", tip,
                                       "--precision", "double", "--out", str(out)])
    if res.exit_code:
        raise SystemExit(res.output)
    m = load_model(out, work / "build")
    names = [lk["urdf_joint"] for lk in chain(read_urdf(path), path, base, tip)["links"]]
    full = pin.buildModelFromUrdf(str(path))
    lock = [full.getJointId(nm) for nm in full.names[1:] if nm not in names]
    pm = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    data = pm.createData()
    rng = np.random.default_rng(1)
    Q, QD, QDD = (rng.uniform(-1.5, 1.5, (states, m.n)) for _ in range(3))

    def pin_mass():
        for q in Q:
            pin.crba(pm, data, q)

    def pin_id():
        for q, qd, qdd in zip(Q, QD, QDD, strict=True):
            pin.rnea(pm, data, q, qd, qdd)

    M_out, tau_out = m.mass(Q), m.inverse_dynamics(Q, QD, QDD)
    rounds = _batch_rounds({
        "mass": lambda: m.mass(Q), "mass_out": lambda: m.mass(Q, out=M_out),
        "pinocchio_mass": pin_mass,
        "inverse_dynamics": lambda: m.inverse_dynamics(Q, QD, QDD),
        "inverse_dynamics_out": lambda: m.inverse_dynamics(Q, QD, QDD, out=tau_out),
        "pinocchio_inverse_dynamics": pin_id})
    # the same numbers on both sides (friction-free arms: rnea is the whole tau)
    k = states // 2
    M_ref = pin.crba(pm, data, Q[k])
    M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
    agree = {"mass": float(np.max(np.abs(m.mass(Q[k]) - M_ref))),
             "inverse_dynamics": float(np.max(np.abs(
                 m.inverse_dynamics(Q[k], QD[k], QDD[k]) - m.friction(QD[k])
                 - pin.rnea(pm, data, Q[k], QD[k], QDD[k]))))}
    q, qd, qdd = Q[0].copy(), QD[0].copy(), QDD[0].copy()
    one = {"mass": _per_call(lambda: m.mass(q), lambda: pin.crba(pm, data, q)),
           "inverse_dynamics": _per_call(lambda: m.inverse_dynamics(q, qd, qdd),
                                         lambda: pin.rnea(pm, data, q, qd, qdd))}
    result = {"n": m.n, "states": states, "agreement_max_abs": agree, "batch": {},
              "one_state": {}}
    for what in ("mass", "inverse_dynamics"):
        theirs = rounds[f"pinocchio_{what}"]
        fresh = [t / o for t, o in zip(theirs, rounds[what], strict=True)]
        into = [t / o for t, o in zip(theirs, rounds[f"{what}_out"], strict=True)]
        speedup = statistics.median(fresh)
        ours, pin_s = statistics.median(rounds[what]), statistics.median(theirs)
        result["batch"][what] = {
            "ours_s": ours, "pinocchio_loop_s": pin_s,
            "ours_states_per_s": states / ours, "pinocchio_states_per_s": states / pin_s,
            "speedup": speedup, "speedup_rounds": [min(fresh), max(fresh)],
            "target": BATCH_TARGET, "meets_target": speedup >= BATCH_TARGET,
            "into_out_s": statistics.median(rounds[f"{what}_out"]),
            "speedup_into_out": statistics.median(into)}
    for what, (ours, theirs) in one.items():
        ratio = ours / theirs
        result["one_state"][what] = {
            "ours_us": ours * 1e6, "pinocchio_us": theirs * 1e6, "ratio": ratio,
            "target": CALL_TARGET, "meets_target": ratio <= CALL_TARGET}
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="JSON file (default: stdout)")
    ap.add_argument("--states", type=int, default=100_000)
    ap.add_argument("--arms", default=",".join(ARMS))
    args = ap.parse_args()
    try:
        import pinocchio  # noqa: F401
    except ImportError:
        raise SystemExit("bench/model_api.py compares with Pinocchio: make venv installs "
                         "pin and example-robot-data") from None
    with tempfile.TemporaryDirectory(prefix="model-api-") as tmp:
        arms = {a: bench_arm(a, args.states, Path(tmp)) for a in args.arms.split(",")}
    doc = {"machine": {"python": platform.python_version(), "cpu": platform.processor()
                       or platform.machine(), "cores": os.cpu_count(),
                       "note": "a batch runs over the cores (bind/c/batch.c); Pinocchio's "
                               "Python loop on one"},
           "pinocchio": metadata.version("pin"), "arms": arms,
           "all_targets_met": all(v["meets_target"] for a in arms.values()
                                  for part in ("batch", "one_state")
                                  for v in a[part].values())}
    write_result(doc, args.out)


if __name__ == "__main__":
    main()
