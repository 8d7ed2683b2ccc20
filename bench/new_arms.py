"""New-arm benchmark: every step a new user takes, on arms nobody here tuned for.

    python bench/new_arms.py --out bench/results/new_arms.json            # this venv
    python bench/new_arms.py --fresh --out bench/results/new_arms.json    # a new venv:
        # the wheel built from this tree, the newest dependencies its ranges allow

The arms: every 6- and 7-DOF arm of PyPI's example-robot-data that the project does
not ship (ARMS: URDF, base and tip links), each read by codegen from its URDF with a
position task (x, y, z). For each arm, in order, through the command line as a user
would (each step's exit code, wall time and last line of output are recorded; a step
that cannot run because an earlier one failed is "skipped", with the reason):

1. ``codegen URDF --base --tip``        the package (double and float)
2. ``codegen verify``                   every kernel against an independent truth
3. ``hil-run sil`` RV and RVS           a 5 cm circle about the arm's start pose,
                                        ``gains: auto``, 6 s: converged = final
                                        position error under 1 mm
4. ``hil-run excite``                   an identification excitation
5. ``hil-run sil`` + ``identify``        the excitation run with a noisy torque sensor
                                        and an encoder, then WLS with the held-out
                                        validation of the same run's last third
6. ``hil-run sweep``                    20 runs (10 samples x RV, RVS), the initial
                                        dynamic estimate varied 0.5 to 1.5
7. ``hil-run pil --target cortex-m4-qemu``  the float firmware on the emulated M4F, 1 s
8. ``hil-run sil --plant mujoco``       RVS on the arm in MuJoCo
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
_spec = importlib.util.spec_from_file_location("harness", HERE / "harness.py")
harness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(harness)

# name: (URDF under example-robot-data's robots/, base link, tip link, a start pose[,
# the period: 2 ms where not given])
ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0",
            [0.3, -1.2, 1.6, -0.4, 1.2, 0.2]),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "base_link", "tool0",
             [0.3, -1.2, 1.6, -0.4, 1.2, 0.2]),
    "kinova_j2s6s200": ("kinova_description/robots/kinova.urdf", "j2s6s200_link_base",
                        "j2s6s200_end_effector", [0.5, 2.9, 1.3, -2.1, 1.4, 1.3]),
    # the Unitree Z1's wrist: 1.6 N m s/rad of friction on a tiny inertia, more than
    # K: auto may give at 500 Hz (its cap 0.15 / Ts); at 2 ms the circle is lost after
    # 3 s and the loader says "a shorter ts": at 1 kHz, as it advises, RVS converges
    "z1": ("z1_description/urdf/z1.urdf", "link00", "link06",
           [0.2, 1.0, -1.2, 0.3, 0.3, 0.2], 0.001),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_base", "link7",
              [0.2, -0.3, 0.1, 0.8, 0.1, 1.0, 0.2]),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp",
              [0.0, -0.4, 0.0, -2.0, 0.0, 1.7, 0.8]),
    "tiago_arm": ("tiago_description/robots/tiago_no_hand.urdf", "torso_lift_link",
                  "arm_7_link", [0.2, -0.5, -0.2, 1.5, 0.3, 0.4, 0.1]),
}
TIMEOUT = 900  # s: a step that takes longer is stopped and counted failed


class Steps:
    """Runs one arm's commands in order and records each."""

    def __init__(self, bin_dir: Path, work: Path):
        self.bin, self.work, self.rows = bin_dir, work, []

    def run(self, name: str, argv: list[str], ok_codes=(0,), needs: str = "") -> bool:
        failed = [r for r in self.rows if r["step"] == needs and r["status"] != "ok"]
        if failed:
            self.rows.append({"step": name, "status": "skipped",
                              "why": f"{needs} did not succeed"})
            return False
        t0 = time.perf_counter()
        try:
            res = subprocess.run([str(self.bin / argv[0]), *argv[1:]], cwd=self.work,
                                 capture_output=True, text=True, timeout=TIMEOUT)
            code, out = res.returncode, (res.stdout + res.stderr).strip()
        except subprocess.TimeoutExpired:
            code, out = -1, f"stopped after {TIMEOUT} s"
        wall = time.perf_counter() - t0
        lines = [ln for ln in out.splitlines() if ln.strip()]
        said = [ln for ln in lines if not ln.startswith("  ")]
        row = {"step": name, "status": "ok" if code in ok_codes else "failed",
               "exit_code": code, "seconds": round(wall, 2),
               "said": (said or lines or [""])[-1][:300],
               "traceback": "Traceback (most recent call last)" in out}
        self.rows.append(row)
        return row["status"] == "ok"

    def last(self) -> dict:
        return self.rows[-1]


def _scenario(pkg: Path, q_guess: list[float], path: Path, duration: float = 6.0,
              ts: float = 0.002) -> None:
    """A 5 cm circle in the x-z plane about the tool's position at ``q_guess``."""
    sys.path.insert(0, str(ROOT))
    import numpy as np  # noqa: F401  (plant.py's)

    spec = importlib.util.spec_from_file_location("plant", pkg / "plant.py")
    plant = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(plant)
    x0 = plant.fk(q_guess)
    r = 0.05
    path.write_text(f"""name: {pkg.name}-circle
ts: {ts}
duration: {duration}
trajectory:
  type: circle
  axes: [x, z]
  center: [{x0[0] - r:.6f}, {x0[2]:.6f}]
  radius: {r}
  omega: pi
  hold: {{y: {x0[1]:.6f}}}
initial_state: {{q: ik, q_guess: {q_guess}, q_dot: track}}
estimates: {{a_d: {{scale: 0.8}}}}
gains: auto
""")


def _converged(summary: Path) -> dict:
    s = json.loads(summary.read_text())
    final = s["final_position_error"]
    return {"final_position_error_mm": None if final is None else 1e3 * final,
            "converged": bool(final is not None and final < 1e-3
                              and not s["diverged"]["diverged"])}


def bench_arm(name: str, bin_dir: Path, work: Path) -> dict:
    rel, base, tip, q_guess, *rest = ARMS[name]
    ts = rest[0] if rest else 0.002
    urdf = harness.example_robot_urdf(rel)
    work.mkdir(parents=True, exist_ok=True)
    st = Steps(bin_dir, work)
    pkg = work / name
    st.run("codegen", ["codegen", str(urdf), "--base", base, "--tip", tip, "--name", name,
                       "--task", "x,y,z", "--out", str(pkg)])
    st.run("verify", ["codegen", "verify", str(pkg)], needs="codegen")
    sc = work / "circle.yaml"
    result: dict = {"arm": name, "urdf": rel, "base": base, "tip": tip}
    if st.last()["status"] != "skipped" and (pkg / "plant.py").is_file():
        result["n"] = json.loads((pkg / "manifest.json").read_text())["n"]
        _scenario(pkg, q_guess, sc, ts=ts)
        result["ts"] = ts
    for c in ("rv", "rvs"):
        if st.run(f"sil_{c}", ["hil-run", "sil", "--robot", str(pkg), "--scenario", str(sc),
                               "--controller", c, "--out", f"runs/{c}", "--figures", "none",
                               "--quiet"], needs="codegen"):
            st.last().update(_converged(work / "runs" / c / "summary.json"))
            if not st.last()["converged"]:
                st.last()["status"] = "not converged"
    st.run("excite", ["hil-run", "excite", "--robot", str(pkg), "--scenario", str(sc),
                      "--out", "exc.yaml", "--force"], needs="codegen")
    exc = work / "exc.yaml"
    if st.last()["status"] == "ok" and "\nplant:" not in exc.read_text():
        # what a real arm's sensors add: a torque sensor's noise, a 20-bit encoder
        exc.write_text(exc.read_text() + "\nplant:\n  noise: {tau: 0.05}\n"
                       "  encoder_counts: 1048576\n")
    st.run("sil_excitation", ["hil-run", "sil", "--robot", str(pkg), "--scenario", "exc.yaml",
                              "--controller", "rv", "--out", "runs/exc", "--figures", "none",
                              "--quiet"], needs="excite")
    st.run("identify", ["hil-run", "identify", "runs/exc", "--robot", str(pkg),
                        "--method", "wls", "--out", "id.yaml", "--force"],
           needs="sil_excitation")
    st.run("sweep", ["hil-run", "sweep", "--robot", str(pkg), "--scenario", str(sc),
                     "--vary", "a_d_scale=0.5:1.5", "--samples", "10", "--out", "sweep",
                     "--force", "--quiet"], needs="codegen")
    st.run("pil_cortex_m4", ["hil-run", "pil", "--robot", str(pkg), "--scenario", str(sc),
                             "--controller", "rvs", "--target", "cortex-m4-qemu",
                             # lock-step: what the image costs, whatever the link's rate
                             "--allow-overrun",
                             "--duration", "1", "--out", "runs/pil", "--figures", "none",
                             "--quiet", "--force"], needs="codegen")
    if st.last()["status"] == "ok":  # what the board's image uses and costs
        t = json.loads((work / "runs" / "pil" / "summary.json").read_text())["target"]
        st.last().update({k: t.get(k) for k in (
            "memory", "stack_used_octets", "stack_bound_octets",
            "instructions_per_step_mean", "instructions_per_period_mean")})
    st.run("sil_mujoco", ["hil-run", "sil", "--robot", str(pkg), "--scenario", str(sc),
                          "--controller", "rvs", "--plant", "mujoco", "--out", "runs/mj",
                          "--figures", "none", "--quiet", "--force"], needs="codegen")
    if st.last()["status"] == "ok":
        st.last().update(_converged(work / "runs" / "mj" / "summary.json"))
        if not st.last()["converged"]:
            st.last()["status"] = "not converged"
    result["steps"] = st.rows
    result["all_ok"] = all(r["status"] == "ok" for r in st.rows)
    return result


def fresh_venv(where: Path) -> Path:
    """A new venv with the wheel of this tree and the newest versions its ranges allow
    (no constraints.txt), its extras for every step, and example-robot-data."""
    wheels = where / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(wheels), str(ROOT)], check=True)
    wheel = next(wheels.glob("manipgen-*.whl"))
    venv = where / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q"]
    subprocess.run([*pip, "--upgrade", "pip"], check=True)
    subprocess.run([*pip, f"{wheel}[identify,mujoco,mat]", "example-robot-data"], check=True)
    return venv / "bin"


def versions(bin_dir: Path) -> dict:
    code = ("import json, importlib.metadata as m; print(json.dumps({p: m.version(p) for p in "
            "['manipgen', 'sympy', 'symengine', 'casadi', 'numpy', 'matplotlib', "
            "'mujoco-core', 'scipy']}))")
    out = subprocess.run([str(bin_dir / "python"), "-c", code], capture_output=True, text=True)
    return json.loads(out.stdout) if out.returncode == 0 else {"error": out.stderr[-300:]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--fresh", action="store_true",
                    help="build the wheel and a new venv with the newest dependencies")
    ap.add_argument("--arms", default=",".join(ARMS), help="comma-separated subset")
    args = ap.parse_args()
    names = [a for a in args.arms.split(",") if a]
    unknown = [a for a in names if a not in ARMS]
    if unknown:
        raise SystemExit(f"unknown arm(s) {unknown}: choose from {', '.join(ARMS)}")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        bin_dir = fresh_venv(work) if args.fresh else Path(sys.executable).parent
        if shutil.which("qemu-system-arm") is None:
            print("new_arms: qemu-system-arm is missing (make toolchains): PIL will fail",
                  file=sys.stderr)
        env_versions = versions(bin_dir)
        arms = []
        for name in names:
            print(f"new_arms: {name}", file=sys.stderr)
            arms.append(bench_arm(name, bin_dir, work / name))
            for r in arms[-1]["steps"]:
                print(f"  {r['step']:<15} {r['status']:<14} {r.get('seconds', '-')!s:>7} s  "
                      f"{r.get('said', r.get('why', ''))[:90]}", file=sys.stderr)
    doc = {"benchmark": "new_arms", "machine": platform.machine(), "fresh_venv": args.fresh,
           "versions": env_versions, "arms": arms,
           "all_ok": all(a["all_ok"] for a in arms), "wall_time_s": time.perf_counter() - t0,
           "cpu_count": os.cpu_count()}
    harness.write_result(doc, args.out)


if __name__ == "__main__":
    main()
