"""The model API's throughput and per-call cost against Pinocchio's Python bindings, in
the same run on the same arm (the UR5 and the Panda of example-robot-data, codegen'd
from their URDFs).

    python bench/model_api.py --out bench/results/model_api.json [--states 100000]

- batch: N random states through ``m.mass(Q)`` and ``m.inverse_dynamics(Q, QD, QDD)``,
  one call each (over the machine's cores), against ``pin.crba`` and ``pin.rnea`` in a
  Python loop over the same states (what a Pinocchio user writes); best of several
  runs each; target: at least 20x Pinocchio's throughput;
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

    ours_mass = _best(lambda: m.mass(Q), 7)
    ours_id = _best(lambda: m.inverse_dynamics(Q, QD, QDD), 7)
    theirs_mass, theirs_id = _best(pin_mass, 3), _best(pin_id, 3)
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
    batch = {"mass": (ours_mass, theirs_mass), "inverse_dynamics": (ours_id, theirs_id)}
    result = {"n": m.n, "states": states, "agreement_max_abs": agree, "batch": {},
              "one_state": {}}
    for what, (ours, theirs) in batch.items():
        speedup = theirs / ours
        result["batch"][what] = {
            "ours_s": ours, "pinocchio_loop_s": theirs,
            "ours_states_per_s": states / ours, "pinocchio_states_per_s": states / theirs,
            "speedup": speedup, "target": BATCH_TARGET, "meets_target": speedup >= BATCH_TARGET}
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
