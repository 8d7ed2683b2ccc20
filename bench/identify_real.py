"""Identification on logs as real arms write them: the default choices against the best
fixed cutoff found in hindsight, and the held-out error against the noise floor.

    python bench/identify_real.py --out bench/results/identify_real.json \
        [--robots planar3,ur5,panda] [--noise 0.01,0.05]

The log (tests/reallog.py): each arm's own plant (its package's Newton-Euler) along a
multi-sine of 5 harmonics of 0.1 Hz per joint, logged by a 1 kHz loop that runs late
(steps of 0.7 to 1.3 ms, one in 500 delayed by 3 to 9 ms), the torque through a 200 Hz
first-order sensor with white noise (``--noise``, of each joint's RMS torque), 6 % of
the torque samples stale, q quantised like a 2^18-count encoder, q_dot with 2 mrad/s
noise. 21 s: the first 15 s fitted, the last 6 s held out. The UR5 and the Panda are
generated from example-robot-data's URDFs (PyPI), tool frames tool0 and panda_link8;
every arm's joints get what real ones have (package()): a smooth Coulomb and a viscous
friction and a torque sensor's offset, in its plant and its model alike. ``friction``:
those parameters' identified values against the truth.

Per arm and noise level:
- ``default``: ``identify`` with no options (WLS), the cutoff it chose and why, each
  joint's held-out torque error (scored as --validate scores: both sides through one
  filter, twice the held-out data's motion band), and the seconds it took.
- ``fixed``: the same at each cutoff of a grid from 1 to 100 Hz; ``best_single``: the
  grid's cutoff with the least mean error over joints; the default's per-joint ratio to
  it (target: each at most 1.1) and to each joint's own best over the grid.
- ``old_rule``: the cutoff the earlier default gave (10x the band that holds 99.9 % of
  q's power, at most 0.1 fs), its error and its ratio to the default's.
- ``noise_floor``: the error the true parameters make on the same held-out data
  through the same filter (the sensor noise left in the band); ``over_floor``: the
  default's error over it.
- ``truth_error``: the default's torque prediction on the held-out motion from the
  exact states against the exact torque (no noise, no filter): what the parameters
  are worth to a controller.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from harness import write_result  # noqa: E402
from reallog import motion, real_log, split, write_csv  # noqa: E402

from hil_runner.identify import identify, load_samples  # noqa: E402
from hil_runner.identify.filters import default_cutoff  # noqa: E402
from hil_runner.identify.load import validation_samples  # noqa: E402
from hil_runner.identify.solve import Identified  # noqa: E402
from hil_runner.identify.validate import predicted  # noqa: E402
from hil_runner.model import load_model  # noqa: E402
from hil_runner.package import load_package  # noqa: E402

GRID = [1.0, 1.4, 2.0, 2.8, 4.0, 5.6, 8.0, 11.0, 16.0, 23.0, 32.0, 45.0, 64.0, 100.0]
URDFS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
         "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_link8")}


def package(robot: str, work: Path) -> Path:
    """The arm with what real joints and sensors add, generated: its spec (a shipped
    one, or example-robot-data's URDF read by codegen) with every joint given a smooth
    Coulomb friction of 2 % of its torque limit (width 0.05 rad/s), half that in
    viscous friction (N m s/rad), and a torque sensor offset of +-1 % of the limit."""
    import yaml

    codegen = str(Path(sys.executable).parent / "codegen")
    spec, out = work / f"{robot}.yaml", work / robot
    if (out / "manifest.json").is_file():  # the second noise level: made already
        return out
    if robot in URDFS:
        from importlib import metadata

        rel, base, tip = URDFS[robot]
        dist = metadata.distribution("example-robot-data")
        urdf = Path(str(dist.locate_file(
            f"cmeel.prefix/share/example-robot-data/robots/{rel}")))
        subprocess.run([codegen, "generate", str(urdf), "--base", base, "--tip", tip,
                        "--task", "x,y,z", "--name", robot, "--precision", "double",
                        "--out", str(work / f"{robot}-plain"), "--spec-out", str(spec)],
                       check=True, capture_output=True)
    else:
        spec.write_text((ROOT / "robots" / f"{robot}.yaml").read_text())
    doc = yaml.safe_load(spec.read_text())
    for j, link in enumerate(doc["links"]):
        limit = float((link.get("limits") or {}).get("torque") or 10.0)
        link["friction"] = {"viscous": 0.01 * limit, "coulomb": 0.02 * limit,
                            "coulomb_width": 0.05, "offset": (-1) ** j * 0.01 * limit}
    spec.write_text(yaml.safe_dump(doc, sort_keys=False))
    subprocess.run([codegen, "generate", str(spec), "--precision", "double", "--out",
                    str(out)], check=True, capture_output=True)
    return out


def bench_case(robot: str, noise: float, work: Path) -> dict:
    path = package(robot, work)
    pkg = load_package(path)
    m = load_model(path, work / f"build-{robot}")
    log = real_log(m, noise=noise, seed=1)
    fit, held = split(log, 15.0)
    a = write_csv(work / f"{robot}-fit.csv", log, fit)
    b = write_csv(work / f"{robot}-held.csv", log, held)
    check = validation_samples([b], pkg)

    def error(cutoff):
        s = load_samples([a], pkg, cutoff)
        r = identify(pkg, s, "wls")
        return predicted(pkg, check, r).relative, s, r

    t0 = time.perf_counter()
    default, s, r = error(None)
    seconds = time.perf_counter() - t0
    fixed = {}
    for fc in GRID:
        try:
            fixed[fc] = error(fc)[0]
        except Exception as exc:  # noqa: BLE001  (a cutoff too low for the data: said)
            print(f"  {robot} {fc} Hz: {exc}", file=sys.stderr)
    best_fc = min(fixed, key=lambda fc: float(np.mean(fixed[fc])))
    own_best = np.min(np.array(list(fixed.values())), axis=0)
    old_fc = min(default_cutoff(seg.cols["q"], log_rate(log)) for seg in
                 _records(a, pkg)[0].segments)
    old = error(old_fc)[0]
    true = Identified("truth", list(pkg.a_d_names), np.asarray(m.a_d), np.zeros(len(m.a_d)),
                      1.0, np.zeros(pkg.n), 0)
    floor = predicted(pkg, check, true).relative
    q, qd, qdd = motion(m.n, log.t[held], 1)
    exact = m.regressor(q, qd, qd, qdd) @ r.values
    tt = log.tau_true[held]
    truth_error = np.sqrt(np.mean((exact - tt) ** 2, axis=0) / np.mean(tt ** 2, axis=0))

    def listed(v):
        return [round(float(x), 6) for x in v]

    return {
        "n": pkg.n, "p": len(pkg.a_d_names), "noise_rel": noise,
        "log": s.logs[0].sentence(),
        "default": {"cutoff_hz": round(s.choice.cutoff, 4), "why": s.choice.why,
                    "held_out_error": listed(default), "seconds": round(seconds, 2)},
        "fixed": {f"{fc:g}": listed(e) for fc, e in fixed.items()},
        "best_single": {"cutoff_hz": best_fc, "held_out_error": listed(fixed[best_fc])},
        "default_over_best_single": listed(default / fixed[best_fc]),
        "default_over_each_joints_best": listed(default / own_best),
        "old_rule": {"cutoff_hz": round(old_fc, 4), "held_out_error": listed(old),
                     "over_default": listed(old / default)},
        "noise_floor": listed(floor), "over_floor": listed(default / floor),
        "truth_error": listed(truth_error),
        "target_met": bool(np.all(default <= 1.1 * fixed[best_fc])),
        "friction": _friction(pkg, r),
    }


def _friction(pkg, r) -> dict:
    """Each friction and offset parameter's identified value, its truth and deviation."""
    by = {nm: (v, sd) for nm, v, sd in zip(r.names, r.values, r.std, strict=True)}
    out = {}
    for e in pkg.manifest["a_d"]:
        if e["kind"] == "friction":
            v, sd = by[e["name"]]
            out[e["formula"]] = {"value": round(float(v), 6), "truth": e["value"],
                                 "off_in_std": round(float((v - e["value"]) / sd), 2)}
    return out


def log_rate(log) -> float:
    return 1.0 / float(np.median(np.diff(log.t)))


def _records(path: Path, pkg):
    from hil_runner.identify.records import read_sources

    return read_sources([path], pkg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--robots", default="planar3,ur5,panda")
    ap.add_argument("--noise", default="0.01,0.05")
    args = ap.parse_args()
    doc = {}
    with tempfile.TemporaryDirectory(prefix="bench-identify-real-") as tmp:
        for robot in args.robots.split(","):
            for noise in (float(v) for v in args.noise.split(",")):
                print(f"{robot}, noise {noise:g}", file=sys.stderr)
                doc[f"{robot}@{noise:g}"] = bench_case(robot, noise, Path(tmp))
    doc["all_targets_met"] = all(v["target_met"] for v in doc.values())
    write_result(doc, args.out)


if __name__ == "__main__":
    main()
