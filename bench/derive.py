"""Derivation benchmark: wall time and op counts per quantity, planar n = 2..7 and PUMA 560;
the whole package (codegen's model and emission) of the issue's target arms, CPU seconds,
best of two runs in fresh processes, beside in-run anchors (Kane's method in
sympy.physics.mechanics, always; SymPyBotics on the PUMA 560 when it is importable); and
a scaling table of the whole package for planar and spatial chains n = 2..8, CPU seconds
and peak memory, each in a fresh process.

SymPyBotics (github.com/cdsousa/SymPyBotics) is not on PyPI and not a dependency: put
its source folder on PYTHONPATH to time it (``--sympybotics-path DIR`` does that for the
child process). Its model of the PUMA 560 is what the issue timed: geometry, kinematics,
tau, g, c, C, M, the regressor H and its base parameters, with friction.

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

from generator.numeric.base_parameters import find_base_parameters  # noqa: E402
from generator.numeric.casadi_bridge import operation_counts, to_casadi_function  # noqa: E402
from generator.numeric.kernels import kernel_list  # noqa: E402
from generator.numeric.regroup import regrouped_inertias  # noqa: E402
from generator.robot_model import RobotModel  # noqa: E402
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


def heavy_text() -> str:
    """The issue's heavy 6-DOF case: modified DH (a Panda-like geometry), full inertia
    tensors with COMs off every axis, viscous and Coulomb friction on every joint, a tip
    payload, gravity off the base axes, three uncertain lengths."""
    rows = [("0deg", 0.0, 0.333), ("-pi/2", 0.0, 0.0), ("pi/2", 0.0, 0.316),
            ("pi/2", 0.0825, 0.0), ("-pi/2", -0.0825, 0.384), ("pi/2", 0.0, 0.0)]
    links = []
    for i, (alpha, a, d) in enumerate(rows, start=1):
        links.append(f"  - {{name: j{i}, joint: revolute, alpha: '{alpha}', a: {a}, d: {d}, "
                     f"mass: {3.0 - 0.3 * i:.2f}, com: [{0.01 * i:.2f}, -0.02, "
                     f"{0.03 + 0.01 * i:.2f}], inertia: {{xx: {0.03 - 0.002 * i:.3f}, "
                     f"yy: {0.025 + 0.001 * i:.3f}, zz: 0.02, xy: 0.001, xz: -0.0015, "
                     f"yz: 0.002}}, friction: {{viscous: 0.2, coulomb: 0.1}}}}")
    return ("name: heavy6\nconvention: mdh\ngravity: [0.8, -0.5, -9.7]\nlinks:\n"
            + "\n".join(links) + "\npayload: {mass: 0.5, position: [0.0, 0.0, 0.1]}\n"
            "task: [x, y, z]\nkinematics: {uncertain: [a4, a5, d3]}\n")


def panda_urdf() -> Path | None:
    """The Franka Panda's URDF from PyPI's example-robot-data (installed by make venv)."""
    try:
        import importlib.metadata as md

        path = Path(md.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"))
    except Exception:  # noqa: BLE001 (absent or laid out otherwise: the row says so)
        return None
    return path if path.is_file() else None


def target_spec(name: str):
    """A target arm's RobotSpec, by name (``TARGETS``)."""
    if name == "puma560":
        return load_spec(ROOT / "robots" / "puma560.yaml")
    if name == "heavy6":
        return parse_spec(heavy_text(), "heavy6")
    if name == "planar7":
        return parse_spec(planar_text(7), "planar7")
    from generator.spec.urdf import spec_text

    path = panda_urdf()
    return replace(parse_spec(spec_text(path, None, "panda_hand_tcp", "panda", None, None),
                              "panda"), path=str(path))


# issue 12's targets on its machine, CPU seconds of the whole package
TARGETS = {"puma560": 4.0, "panda": 20.0, "heavy6": 12.0, "planar7": 10.0}


def whole_package(spec) -> dict:
    """codegen's model and every file of the package, in this process."""
    import resource

    from generator.emit.package_files import render_package
    from generator.robot_model import build_model

    t0 = time.process_time()
    w0 = time.perf_counter()
    model = build_model(spec)
    render_package(model)
    return {"n": spec.n, "base_parameters": len(model.A_D),
            "cpu_s": round(time.process_time() - t0, 2),
            "wall_s": round(time.perf_counter() - w0, 2),
            "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}


def sympybotics_puma() -> dict:
    """SymPyBotics' full model of the PUMA 560 (the issue's reference run), from our
    spec's DH table, in this process: CPU seconds."""
    import numpy as np

    if not hasattr(np, "mat"):  # SymPyBotics predates NumPy 2, which dropped np.mat
        np.mat = np.asmatrix
    import sympybotics

    spec = load_spec(ROOT / "robots" / "puma560.yaml")
    t0 = time.process_time()
    rows = [(lk.alpha.text, lk.a, lk.d, "q") for lk in spec.links]
    rbtdef = sympybotics.RobotDef("puma560", rows, dh_convention="standard")
    rbtdef.frictionmodel = {"Coulomb", "viscous"}
    rbt = sympybotics.RobotDynCode(rbtdef, verbose=False)
    rbt.calc_base_parms()
    return {"cpu_s": round(time.process_time() - t0, 2), "base_parameters": rbt.dyn.n_base}


def _child(args: list[str], timeout: float, env: dict | None = None) -> dict:
    import subprocess

    try:
        out = subprocess.run([sys.executable, __file__, *args], capture_output=True,
                             text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {"timeout_s": timeout}
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else
                f"exit {out.returncode}"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def targets(timeout: float, sympybotics_path: str | None) -> dict:
    """Each target arm's whole package, best of two fresh processes; the PUMA's runs
    alternate with SymPyBotics' when it is importable (the ratio is the measure: both
    ran on this machine, in turn)."""
    import os

    env = dict(os.environ)
    if sympybotics_path:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [sympybotics_path,
                                                          env.get("PYTHONPATH")]))
    probe = _child(["--probe-sympybotics"], 60, env)
    have_spb = probe.get("available", False)
    out: dict = {}
    for name, target in TARGETS.items():
        if name == "panda" and panda_urdf() is None:
            out[name] = {"skipped": "example-robot-data is not installed (make venv)"}
            continue
        runs, spb = [], []
        for _ in range(2):
            runs.append(_child(["--target", name], timeout))
            if name == "puma560" and have_spb:
                spb.append(_child(["--sympybotics-puma"], timeout, env))
        good = [r for r in runs if "cpu_s" in r]
        row = dict(min(good, key=lambda r: r["cpu_s"])) if good else {"runs": runs}
        row["issue_target_cpu_s"] = target
        if name == "puma560":
            good_spb = [r for r in spb if "cpu_s" in r]
            if good_spb and good:
                best = min(r["cpu_s"] for r in good_spb)
                row["sympybotics"] = {"cpu_s": best, "runs": spb,
                                      "ratio_ours_over_sympybotics": round(
                                          row["cpu_s"] / best, 3),
                                      "target_ratio": round(4.0 / 11.7, 3)}
            else:
                row["sympybotics"] = {"available": False, "probe": probe, "runs": spb,
                                      "how": "--sympybotics-path DIR (a SymPyBotics "
                                             "checkout) or PYTHONPATH"}
        out[name] = row
        print(f"target {name}: {row}", file=sys.stderr)
    return out


def spatial_text(n: int) -> str:
    """A generic spatial chain (standard DH): alternating twists, full inertia tensors,
    COMs off the axes, friction on every joint; a_i and d_i of every joint uncertain."""
    links = []
    for i in range(1, n + 1):
        alpha = "pi/2" if i % 2 else "-pi/2"
        a, d = 0.05 + 0.01 * i, 0.1 - 0.005 * i
        links.append(f"  - {{name: j{i}, joint: revolute, a: {a:.3f}, alpha: {alpha}, "
                     f"d: {d:.3f}, mass: {2.0 - 0.15 * i:.2f}, com: [0.01, 0.02, 0.03], "
                     f"inertia: {{xx: 0.02, yy: 0.03, zz: 0.025, xy: 0.001, xz: -0.002, "
                     f"yz: 0.0015}}, friction: {{viscous: 0.1, coulomb: 0.05}}}}")
    unc = ", ".join(f"a{i}" for i in range(1, n + 1))
    task = "[x, y, z]" if n >= 3 else "[x, y]"
    return (f"name: chain{n}\nconvention: dh\nlinks:\n" + "\n".join(links)
            + f"\ntask: {task}\nkinematics: {{uncertain: [{unc}]}}\n")


def one_package(kind: str, n: int) -> dict:
    """The whole package of one arm in this process: CPU seconds and peak RSS."""
    import resource

    from generator.emit.package_files import render_package
    from generator.robot_model import build_model

    text = planar_text(n) if kind == "planar" else spatial_text(n)
    t0 = time.process_time()
    w0 = time.perf_counter()
    model = build_model(parse_spec(text, f"{kind}{n}"))
    render_package(model)
    return {"kind": kind, "n": n, "base_parameters": len(model.A_D),
            "cpu_s": round(time.process_time() - t0, 2),
            "wall_s": round(time.perf_counter() - w0, 2),
            "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}


def scaling(max_n: int, timeout: float) -> list[dict]:
    import subprocess

    rows = []
    for kind in ("planar", "spatial"):
        for n in range(2, max_n + 1):
            try:
                out = subprocess.run([sys.executable, __file__, "--one", kind, str(n)],
                                     capture_output=True, text=True, timeout=timeout,
                                     check=True).stdout
                rows.append(json.loads(out.strip().splitlines()[-1]))
            except subprocess.TimeoutExpired:
                rows.append({"kind": kind, "n": n, "timeout_s": timeout})
            print(f"scaling {kind} n={n}: {rows[-1]}", file=sys.stderr)
    return rows


def measure(spec) -> dict:
    t0 = time.perf_counter()
    kin = derive_kinematics(spec)
    t1 = time.perf_counter()
    dyn = derive_dynamics(spec, kin)
    t2 = time.perf_counter()
    base = find_base_parameters(spec, kin, dyn)
    # as build_model does: the plant recursion in regrouped inertias
    dyn = replace(dyn, plant=replace(dyn.plant, inertias=regrouped_inertias(
        spec.n, dyn.truth, base, dyn.plant, kin.q)))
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


def _kane(n: int, links) -> tuple[float, object, list]:
    """Kane's method (sympy.physics.mechanics) on a serial chain: ``links(q, u, N, O)``
    returns its bodies and loads; CPU seconds to form the mass matrix and forcing, the
    KanesMethod and q."""
    from sympy.physics import mechanics as me

    t0 = time.process_time()
    q = me.dynamicsymbols(f"q1:{n + 1}")
    u = me.dynamicsymbols(f"u1:{n + 1}")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    bodies, loads = links(q, u, N, O)
    kane = me.KanesMethod(N, q_ind=q, u_ind=u, kd_eqs=[qi.diff() - ui
                                                        for qi, ui in zip(q, u, strict=True)])
    kane.kanes_equations(bodies, loads)
    kane.mass_matrix, kane.forcing  # noqa: B018 (what is timed: both formed)
    return time.process_time() - t0, kane, q


def kane_planar(n: int) -> float:
    """The in-run anchor: Kane's method for the same planar arm of rods (mass matrix and
    forcing, gravity along -y), seconds of CPU. A tool users would otherwise pick, timed
    in the same process on the same machine."""
    import sympy as sp
    from sympy.physics import mechanics as me

    def links(q, u, N, O):
        g = sp.Float(9.81)
        bodies, loads = [], []
        parent, joint = N, O
        for i in range(n):
            length = sp.Float(0.3 - 0.02 * (i + 1))
            mass = sp.Float(1.0 - 0.1 * (i + 1))
            A = parent.orientnew(f"A{i + 1}", "Axis", [q[i], parent.z])
            A.set_ang_vel(parent, u[i] * parent.z)
            com = joint.locatenew(f"C{i + 1}", length / 2 * A.x)
            com.v2pt_theory(joint, N, A)
            inertia = me.inertia(A, 0, mass * length**2 / 12, mass * length**2 / 12)
            bodies.append(me.RigidBody(f"B{i + 1}", com, A, mass, (inertia, com)))
            loads.append((com, -mass * g * N.y))
            tip = joint.locatenew(f"P{i + 2}", length * A.x)
            tip.v2pt_theory(joint, N, A)
            parent, joint = A, tip
        return bodies, loads

    return _kane(n, links)[0]


def kane_dh(spec) -> tuple[float, float]:
    """The same anchor for a standard-DH arm (the PUMA 560): Kane's method on the spec's
    links (Rz(theta + q) Tz(d) Tx(a) Rx(alpha), COM and inertia in frame i), CPU
    seconds to form M and the forcing; and the largest difference of its M from the
    generated plant's at one random q (the two are the same arm)."""
    import numpy as np
    import sympy as sp
    from sympy.physics import mechanics as me

    def links(q, u, N, O):
        gravity = spec.gravity[0] * N.x + spec.gravity[1] * N.y + spec.gravity[2] * N.z
        frame, origin, bodies, loads = N, O, [], []
        for i, lk in enumerate(spec.links):
            A = frame.orientnew(f"A{i}", "Axis", [q[i] + sp.nsimplify(lk.theta.value),
                                                  frame.z])
            A.set_ang_vel(frame, u[i] * frame.z)
            P = origin.locatenew(f"P{i}", lk.d * frame.z + lk.a * A.x)
            B = A.orientnew(f"B{i}", "Axis", [sp.nsimplify(lk.alpha.value), A.x])
            B.set_ang_vel(A, 0)
            P.v2pt_theory(origin, N, A)
            com = P.locatenew(f"C{i}", lk.com[0] * B.x + lk.com[1] * B.y + lk.com[2] * B.z)
            com.v2pt_theory(P, N, B)
            I = lk.inertia  # noqa: N806
            inertia = me.inertia(B, I[0][0], I[1][1], I[2][2], I[0][1], I[1][2], I[0][2])
            bodies.append(me.RigidBody(f"b{i}", com, B, lk.mass, (inertia, com)))
            loads.append((com, lk.mass * gravity))
            frame, origin = B, P
        return bodies, loads

    cpu, kane, q = _kane(spec.n, links)
    from hil_runner.package import load_package

    qq = np.random.default_rng(0).uniform(-1, 1, spec.n)
    Mk = np.array(kane.mass_matrix.subs(dict(zip(q, qq, strict=True))).evalf(), dtype=float)
    M = load_package(ROOT / "generated" / spec.name).plant.mass_matrix(qq)
    return cpu, float(np.abs(Mk - M).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="bench/results/derive.json")
    ap.add_argument("--max-n", type=int, default=7)
    ap.add_argument("--scaling-max-n", type=int, default=8)
    ap.add_argument("--scaling-timeout", type=float, default=600.0)
    ap.add_argument("--sympybotics-path", default=None,
                    help="a SymPyBotics source folder, for the PUMA 560 anchor")
    ap.add_argument("--only-targets", action="store_true",
                    help="the target arms and anchors only (no per-quantity runs, no "
                         "scaling table)")
    ap.add_argument("--one", nargs=2, metavar=("KIND", "N"), help=argparse.SUPPRESS)
    ap.add_argument("--target", help=argparse.SUPPRESS)
    ap.add_argument("--sympybotics-puma", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--probe-sympybotics", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one_package(args.one[0], int(args.one[1]))))
        return
    if args.target:
        print(json.dumps(whole_package(target_spec(args.target))))
        return
    if args.sympybotics_puma:
        print(json.dumps(sympybotics_puma()))
        return
    if args.probe_sympybotics:
        import importlib.util

        print(json.dumps({"available": importlib.util.find_spec("sympybotics") is not None}))
        return
    machine = {"python": platform.python_version(), "cpu": platform.processor(),
               "system": platform.platform()}
    if args.only_targets:
        doc = {"machine": machine,
               "targets": targets(args.scaling_timeout, args.sympybotics_path)}
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
        print(f"wrote {args.out}", file=sys.stderr)
        return
    results = []
    for n in range(2, args.max_n + 1):
        t0 = time.process_time()
        results.append(measure(parse_spec(planar_text(n), f"planar{n}")))
        ours = time.process_time() - t0
        kane = kane_planar(n)
        results[-1]["anchor"] = {"kane_cpu_s": kane, "ours_cpu_s": ours,
                                 "ratio_ours_over_kane": ours / kane if kane else None,
                                 "note": "Kane: M and forcing only; ours: the whole model "
                                         "and every kernel in CasADi"}
        print(f"planar{n}: {results[-1]['seconds']['whole_model']:.2f} s model; CPU ours "
              f"{ours:.2f} s vs Kane {kane:.2f} s", file=sys.stderr)
    puma = load_spec(ROOT / "robots" / "puma560.yaml")
    t0 = time.process_time()
    results.append(measure(puma))
    ours = time.process_time() - t0
    kane, m_diff = kane_dh(puma)
    results[-1]["anchor"] = {"kane_cpu_s": kane, "ours_cpu_s": ours,
                             "ratio_ours_over_kane": ours / kane if kane else None,
                             "kane_M_minus_generated_M_max": m_diff,
                             "note": "Kane: M and forcing only, unsimplified; ours: the whole "
                                     "model and every kernel in CasADi"}
    print(f"puma560: {results[-1]['seconds']['whole_model']:.2f} s model; CPU ours "
          f"{ours:.2f} s vs Kane {kane:.2f} s (|M_kane - M| {m_diff:.1e})", file=sys.stderr)
    doc = {"machine": machine,
           "op_count_references": {"puma560_regressor_id_mul_add_sympybotics": [712, 483],
                                   "puma560_inverse_dynamics_mul_add_sympybotics": [503, 401]},
           "targets": targets(args.scaling_timeout, args.sympybotics_path),
           "results": results,
           "scaling": scaling(args.scaling_max_n, args.scaling_timeout)}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
