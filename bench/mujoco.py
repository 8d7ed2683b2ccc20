"""MuJoCo benchmark: the closed loop against an engine the derivation did not make.

    python bench/mujoco.py --out bench/results/mujoco.json

1. Agreement, with nothing added: MuJoCo's inverse dynamics (mj_inverse) against the
   package's M q_ddot + C q_dot + G + F on random states; a 10 s RVS closed loop on
   MuJoCo against the same loop on the generated plant (largest q and tau difference).
   Arms: the paper's planar3, the UR5 (pose task, 2 kg payload: scenarios/ur5-pose.yaml)
   and the Panda (a position circle), the last two from example-robot-data's URDFs.
2. Speed: the MuJoCo loop's real-time factor beside the generated plant's in the same
   (Python) loop and the C loop's, in the same run: the ratios are what carries over
   between machines.
3. Robustness with gains: auto, RV and RVS on the UR5 and the Panda: each unmodeled
   item alone, raised until the run no longer converges (final position error under
   1 mm, and orientation under 10 mrad on the pose task, after 10 s): rotor armature as
   a fraction of each joint's own inertia M_ii(q0), sensing delay in periods, and dry
   friction the controller does not know (MuJoCo's frictionloss) as a fraction of each
   joint's torque limit. The table reports the largest value tried that converged.
"""

from __future__ import annotations

import argparse
import importlib.util
import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# this file is bench/mujoco.py: with bench/ on the path, ``import mujoco`` would find it
# instead of MuJoCo; the harness is loaded by its path
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE]
sys.path.insert(0, str(ROOT))
_spec = importlib.util.spec_from_file_location("harness", HERE / "harness.py")
harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(harness)
example_robot_urdf, write_result = harness.example_robot_urdf, harness.write_result

from hil_runner import runs  # noqa: E402
from hil_runner.loop.mujoco_plant import MujocoPlant  # noqa: E402
from hil_runner.package import load_package  # noqa: E402
from hil_runner.report.metrics import summarise  # noqa: E402
from hil_runner.scenario import load_scenario  # noqa: E402
from hil_runner.scenario.definitions import Unmodeled  # noqa: E402

PANDA_Q = [0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8]
ARMATURE = [0.0, 0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 4.0]  # of M_ii(q0)
DELAY = [0, 1, 2, 3, 4, 6, 8, 12]  # periods
FRICTION = [0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2]  # of each joint's torque limit
TOLERANCE, TURN_TOLERANCE = 1e-3, 1e-2  # m, rad: a converged run's final errors


def _codegen(args: list[str]) -> None:
    from click.testing import CliRunner

    from generator.cli import main as codegen

    res = CliRunner().invoke(codegen, args)
    if res.exit_code:
        raise SystemExit(res.output)


def arms(work: Path) -> dict[str, tuple[Path, Path]]:
    """name: (package, scenario) of each arm benchmarked."""
    out = {"planar3": (ROOT / "generated" / "planar3", ROOT / "scenarios" / "paper.yaml")}
    from generator.spec.urdf import spec_text

    ur5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    spec = work / "ur5.yaml"
    spec.write_text(spec_text(ur5, "base_link", "tool0", name="ur5",
                              task=["x", "y", "z", "rx", "ry", "rz"],
                              uncertain=["o2_y", "o3_z"],
                              extra="payload: {mass: 0.5, position: tip}"))
    _codegen([str(spec), "--precision", "double", "--out", str(work / "ur5")])
    sc = work / "ur5-pose.yaml"
    sc.write_text((ROOT / "scenarios" / "ur5-pose.yaml").read_text()
                  .replace("duration: 6.0", "duration: 10.0"))
    out["ur5"] = (work / "ur5", sc)
    panda = example_robot_urdf("panda_description/urdf/panda.urdf")
    _codegen([str(panda), "--base", "panda_link0", "--tip", "panda_hand_tcp",
              "--precision", "double", "--out", str(work / "panda")])
    pkg = load_package(work / "panda")
    x0 = pkg.plant.fk(np.array(PANDA_Q))
    r = 0.05
    sc = work / "panda-circle.yaml"
    sc.write_text(f"""name: panda-circle
ts: 0.002
duration: 10.0
trajectory:
  type: circle
  axes: [x, z]
  center: [{x0[0] - r:.6f}, {x0[2]:.6f}]
  radius: {r}
  omega: pi
  hold: {{y: {x0[1]:.6f}}}
initial_state: {{q: ik, q_guess: {PANDA_Q}, q_dot: track}}
estimates: {{a_d: {{scale: 0.8}}}}
gains: auto
""")
    out["panda"] = (work / "panda", sc)
    return out


def inverse_agreement(pkg, build: Path, states: int = 200) -> float:
    plant = MujocoPlant(pkg, 0.002, build_dir=build)
    p, rng, worst = pkg.plant, np.random.default_rng(0), 0.0
    for _ in range(states):
        q, qd, qdd = (rng.uniform(-1.5, 1.5, pkg.n) for _ in range(3))
        ref = p.mass_matrix(q) @ qdd + p.coriolis(q, qd) @ qd + p.gravity(q) + p.friction(qd)
        worst = max(worst, float(np.max(np.abs(plant.inverse(q, qd, qdd) - ref))
                                 / max(1.0, float(np.max(np.abs(ref))))))
    return worst


def _run(pkg, sc, builds, controller: str, plant: str, loop: str = "python"):
    ctrl = runs.controller(pkg, sc, controller, "double", builds)
    return runs.run(pkg, sc, ctrl, loop=loop, plant=plant, builds=builds)


def agreement(name: str, pkg_path: Path, sc_path: Path, build: Path) -> dict:
    pkg = load_package(pkg_path)
    sc = load_scenario(sc_path, pkg)
    builds = runs.Builds(build)
    got = {kind: _run(pkg, sc, builds, "rvs", kind) for kind in ("c", "mujoco")}
    fast = _run(pkg, sc, builds, "rvs", "c", loop="auto")
    a, b = got["c"].log, got["mujoco"].log
    factor = {k: sc.duration / v.wall for k, v in got.items()}
    return {"arm": name, "n": pkg.n, "task": pkg.manifest["task"], "ts": sc.ts,
            "inverse_dynamics_max_relative": inverse_agreement(pkg, build),
            "closed_loop_seconds": sc.duration,
            "max_q_difference_rad": float(np.max(np.abs(a.q - b.q))),
            "max_tau_difference": float(np.max(np.abs(a.tau - b.tau))),
            "mujoco": builds.plant(pkg, sc, "mujoco").describe(),
            "real_time_factor": {"mujoco_python_loop": factor["mujoco"],
                                 "generated_plant_python_loop": factor["c"],
                                 f"{fast.loop}_loop": sc.duration / fast.wall},
            "mujoco_over_generated_plant_time": got["mujoco"].wall / got["c"].wall}


def _outcome(pkg, sc, log, controller: str) -> dict:
    """converged, and if not how: diverged, or the final errors it ended at."""
    s = summarise(pkg, sc, log, controller, "sil", "double", duration=sc.duration)
    final, turn = s["final_position_error"], s.get("final_orientation_error")
    diverged = bool(s["diverged"]["diverged"])
    ok = (not diverged and final is not None and final < TOLERANCE
          and (turn is None or turn < TURN_TOLERANCE))
    return {"converged": ok, "diverged": diverged, "final_position_error_m": final,
            "final_orientation_error_rad": turn}


def robustness(name: str, pkg_path: Path, sc_path: Path, build: Path) -> dict:
    """For each item alone: the runs' outcome at each value, up to the first that did
    not converge, and the largest value that converged."""
    pkg = load_package(pkg_path)
    base = load_scenario(sc_path, pkg)
    builds = runs.Builds(build)
    M0 = np.diag(np.asarray(pkg.plant.mass_matrix(base.q0), float))
    limits = np.array([j["torque_limit"] or 0.0 for j in pkg.manifest["joints"]], float)
    items = {"armature_ratio": (ARMATURE, lambda v: Unmodeled(armature=v * M0)),
             "delay_periods": (DELAY, lambda v: Unmodeled(delay=int(v))),
             "frictionloss_of_torque_limit": (FRICTION,
                                              lambda v: Unmodeled(frictionloss=v * limits))}
    out = {}
    for controller in ("rv", "rvs"):
        for item, (values, make) in items.items():
            outcome, largest = [], None
            for v in values:
                sc = replace(base, plant=replace(base.plant, unmodeled=make(v)))
                got = _outcome(pkg, sc, _run(pkg, sc, builds, controller, "mujoco").log,
                               controller)
                outcome.append({"value": v, **got})
                if not got["converged"]:
                    break
                largest = v
            out.setdefault(controller, {})[item] = {
                "runs": outcome, "largest_converged": largest,
                "beyond_the_grid": all(o["converged"] for o in outcome)
                and len(outcome) == len(values)}
    return {"arm": name, "ts": base.ts, "duration": base.duration, **out}


def _cell(e: dict) -> str:
    v = e["largest_converged"]
    if e["beyond_the_grid"]:
        return f">= {v:g}"
    last = e["runs"][-1]
    how = "diverged" if last["diverged"] else \
        f"{1e3 * last['final_position_error_m']:.2g} mm" if \
        last["final_position_error_m"] is not None and \
        last["final_position_error_m"] >= TOLERANCE else \
        f"{1e3 * last['final_orientation_error_rad']:.2g} mrad"
    return f"{'none' if v is None else f'{v:g}'} ({last['value']:g}: {how})"


def table(rob: list[dict]) -> str:
    lines = ["| arm | controller | armature (of M_ii) | delay (periods) | dry friction "
             "(of the torque limit) |", "|---|---|---:|---:|---:|"]
    for r in rob:
        for c in ("rv", "rvs"):
            cells = [_cell(r[c][item]) for item in
                     ("armature_ratio", "delay_periods", "frictionloss_of_torque_limit")]
            lines.append(f"| {r['arm']} | {c.upper()} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--no-robustness", action="store_true", help="agreement and speed only")
    args = ap.parse_args()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        build = work / "build"
        cases = arms(work)
        agree = [agreement(name, *case, build) for name, case in cases.items()]
        for a in agree:
            print(f"{a['arm']}: inverse {a['inverse_dynamics_max_relative']:.1e}, closed "
                  f"loop q {a['max_q_difference_rad']:.1e} rad, tau "
                  f"{a['max_tau_difference']:.1e}", file=sys.stderr)
        rob = [] if args.no_robustness else \
            [robustness(name, *cases[name], build) for name in ("ur5", "panda")]
    doc = {"benchmark": "mujoco", "machine": platform.machine(),
           "python": platform.python_version(), "agreement": agree, "robustness": rob,
           "robustness_table": table(rob) if rob else None,
           "criterion": f"final position error < {TOLERANCE * 1e3:g} mm and orientation "
                        f"< {TURN_TOLERANCE * 1e3:g} mrad, no divergence",
           "targets": {"max_q_difference_rad": 1e-6, "inverse_dynamics_max_relative": 1e-10},
           "met": all(a["max_q_difference_rad"] < 1e-6
                      and a["inverse_dynamics_max_relative"] < 1e-10 for a in agree),
           "wall_time_s": time.perf_counter() - t0}
    if rob:
        print(doc["robustness_table"], file=sys.stderr)
    write_result(doc, args.out)


if __name__ == "__main__":
    main()
