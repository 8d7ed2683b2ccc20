"""Derivation benchmark: wall time and op counts per quantity, planar n = 2..7 and PUMA 560.

Writes JSON (``--out``). Op counts are of the CasADi algorithm after CSE (what the
emitted C computes): mul, add, div, sqrt, trig and other calls.
Reference (issue 2): PUMA 560 base regressor H(q, qd, qdd) SymPyBotics 712 mul + 483 add;
its inverse dynamics 503 + 401; OpenSYMORO Newton-Euler 305 + 244.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from generator.model import RobotModel  # noqa: E402
from generator.numeric.base_parameters import find_base_parameters  # noqa: E402
from generator.numeric.casadi_bridge import operation_counts, to_casadi_function  # noqa: E402
from generator.numeric.kernels import kernel_list  # noqa: E402
from generator.numeric.regroup import regrouped_inertias  # noqa: E402
from generator.spec import load_spec, parse_spec  # noqa: E402
from generator.symbolic.dynamics import derive_dynamics  # noqa: E402
from generator.symbolic.kinematics import derive_kinematics  # noqa: E402


def planar_text(n: int) -> str:
    links = "\n".join(f"  - {{name: l{i}, joint: revolute, length: {0.3 - 0.02 * i:.2f}, "
                      f"mass: {1.0 - 0.1 * i:.1f}, inertia: rod}}" for i in range(1, n + 1))
    unc = ", ".join(f"l{i}" for i in range(1, n + 1))
    task = "[x, y, phi]" if n >= 3 else "[x, y]"
    return (f"name: planar{n}\nconvention: planar\ngravity: [0, -9.81, 0]\nlinks:\n{links}\n"
            f"task: {task}\nkinematics: {{uncertain: [{unc}]}}\n")


def measure(spec) -> dict:
    t0 = time.perf_counter()
    kin = derive_kinematics(spec)
    t1 = time.perf_counter()
    dyn = derive_dynamics(spec, kin)
    t2 = time.perf_counter()
    base = find_base_parameters(spec, kin, dyn)
    # as build_model does: the plant recursion in regrouped inertias
    dyn = replace(dyn, plant=replace(dyn.plant, inertias=regrouped_inertias(
        spec, kin, base, dyn.plant, kin.q)))
    t3 = time.perf_counter()
    model = RobotModel(spec=spec, kin=kin, dyn=dyn, base=base)
    ops = {}
    for k in kernel_list(model):
        fn = to_casadi_function(k.name, k.inputs, k.outputs, k.build)
        ops[k.name] = operation_counts(fn)
    t4 = time.perf_counter()
    return {"robot": spec.name, "n": spec.n, "base_parameters": len(base.parameters),
            "seconds": {"kinematics": t1 - t0, "dynamics": t2 - t1, "base_parameters": t3 - t2,
                        "whole_model": t3 - t0, "kernels_to_casadi": t4 - t3},
            "ops": ops}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="bench/results/derive.json")
    ap.add_argument("--max-n", type=int, default=7)
    args = ap.parse_args()
    results = []
    for n in range(2, args.max_n + 1):
        results.append(measure(parse_spec(planar_text(n), f"planar{n}")))
        print(f"planar{n}: {results[-1]['seconds']['whole_model']:.2f} s", file=sys.stderr)
    results.append(measure(load_spec(ROOT / "robots" / "puma560.yaml")))
    print(f"puma560: {results[-1]['seconds']['whole_model']:.2f} s", file=sys.stderr)
    doc = {"machine": {"python": platform.python_version(), "cpu": platform.processor(),
                       "system": platform.platform()},
           "targets": {"planar3_whole_model_s": 1.0, "puma560_whole_model_s": 15.0,
                       "puma560_regressor_id_mul_add_sympybotics": [712, 483],
                       "puma560_inverse_dynamics_mul_add_sympybotics": [503, 401]},
           "results": results}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
