"""Target checks: stack use per function (-fstack-usage) and code size of the float
firmware core, kernels and controller, on the 16-bit-int stand-ins (avr-gcc, and clang
for msp430), for every generated package; and the firmware on an emulated Arm
Cortex-M4F (hil-run pil --target cortex-m4-qemu), per shipped arm and controller: image
size, stack high-water mark, instructions per control step (mean and worst, QEMU's
icount), the share of the period at a stated clock, the distance from float SIL, and
beside it the C28x estimate of bench/sil.py; each run's cycles a period estimated from
the instructions it ran (pil --cycles, docs/target.md), the STM32F405 and Cortex-M7
targets beside the M4F, and the PUMA 560 at 1 kHz as it fits a board (TELEMETRY in
pieces every 20th period, the reference on the target, 1.5 Mbaud).

    python bench/target.py --out bench/results/target.json [--seconds 2]

The C28x itself (cl2000) is not available here; avr-gcc -Os is a 16-bit-int, 32-bit
double (COFF-like) model. Sizes are bytes of .text/.data/.bss of each object. The
Cortex-M4F's share of a period assumes M4_CLOCK_HZ (an STM32F405's 168 MHz) and
M4_CPI cycles per instruction (1: the M4 issues most instructions in one cycle; flash
wait states, VDIV/VSQRT (14 cycles) and taken branches make a real part slower, so the
share is a lower bound at that clock).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
M4_CLOCK_HZ = 168e6
M4_CPI = 1.0
SCENARIOS = {"planar3": "paper", "puma560": "puma560-circle", "scara4": "scara4-circle"}
FILES = ["kernels_float.c", "controller_float.c", "firmware/firmware.c", "firmware/protocol.c"]
WARN = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wdouble-promotion", "-Wconversion",
        "-Wfloat-conversion", "-Wsign-conversion", "-Werror"]


def avr(pkg: Path, tmp: Path) -> dict:
    out: dict = {"files": {}}
    for rel in FILES:
        obj = tmp / (Path(rel).stem + ".o")
        subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-Os", "-fstack-usage", *WARN, "-c",
                        str(pkg / rel), "-o", str(obj)], check=True, cwd=tmp)
        su = obj.with_suffix(".su")
        stack = {}
        for line in su.read_text().splitlines():
            where, size, kind = line.rsplit("\t", 2)
            stack[where.rsplit(":", 1)[-1]] = {"bytes": int(size), "kind": kind}
        size = subprocess.run(["avr-size", str(obj)], capture_output=True, text=True,
                              check=True).stdout.splitlines()[1].split()
        worst = max(stack.items(), key=lambda kv: kv[1]["bytes"]) if stack else ("-", {})
        out["files"][rel] = {"text": int(size[0]), "data": int(size[1]), "bss": int(size[2]),
                             "max_stack_function": worst[0],
                             "max_stack_bytes": worst[1].get("bytes", 0),
                             "stack": stack}
    return out


def msp430(pkg: Path) -> dict:
    res = subprocess.run(["clang", "-print-resource-dir"], capture_output=True, text=True)
    inc = ["-isystem", str(ROOT / "tests" / "c" / "include"), "-isystem",
           res.stdout.strip() + "/include"]
    ok = {}
    for rel in FILES:
        proc = subprocess.run(["clang", "--target=msp430", "-ffreestanding", "-nostdinc", *inc,
                               *WARN, "-c", str(pkg / rel), "-o", "/dev/null"],
                              capture_output=True, text=True)
        ok[rel] = proc.returncode == 0
    return {"warning_free": ok}


def _hil_run(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "hil_runner.cli", *args, "-q"], check=True,
                   cwd=ROOT, stdout=subprocess.DEVNULL)


def _board_and_sil(pkg: Path, law: str, target: str, seconds: float, tmp: Path
                   ) -> tuple[dict, bool, dict]:
    """A PIL run of ``law`` on ``target`` beside its float SIL twin: the board's summary,
    whether the logs are equal bit for bit, and their largest distance per signal."""
    board, sil = tmp / f"{pkg.name}-{law}-{target}", tmp / f"{pkg.name}-{law}-{target}-sil"
    common = ["--robot", str(pkg), "--scenario", SCENARIOS[pkg.name], "--controller", law,
              "--duration", repr(seconds), "--figures", "none"]
    _hil_run("pil", "--target", target, *common, "--allow-overrun", "--out", str(board))
    _hil_run("sil", "--precision", "float", *common, "--out", str(sil))
    with np.load(board / "log.npz") as a, np.load(sil / "log.npz") as b:
        distance = {k: float(np.abs(a[k].astype(float) - b[k]).max())
                    for k in ("tau", "x", "a_d_hat", "a_k_hat")}
        equal = all(np.array_equal(a[k], b[k]) for k in b.files)
    return json.loads((board / "summary.json").read_text()), equal, distance


def cortex_m4(pkg: Path, law: str, seconds: float, tmp: Path) -> dict:
    """One run of ``law`` on the emulated Cortex-M4F and its float SIL twin."""
    from sil import cycle_estimate

    from hil_runner.package import load_package
    from hil_runner.scenario import load_scenario, resolve_scenario

    scenario = SCENARIOS[pkg.name]
    summary, equal, distance = _board_and_sil(pkg, law, "cortex-m4-qemu", seconds, tmp)
    target, budget = summary["target"], summary["link"]["budget"]
    p = load_package(pkg)
    ts = load_scenario(resolve_scenario(scenario), p).ts
    mean, worst = target["instructions_per_step_mean"], target["instructions_per_step_max"]
    c28x = cycle_estimate(p, law)
    return {"scenario": scenario, "ts": ts, "seconds": seconds,
            "flash_octets": target["memory"]["FLASH"]["used"],
            "ram_octets": target["memory"]["RAM"]["used"],
            "stack_used_octets": target["stack_used_octets"],
            "stack_bound_octets": target.get("stack_bound_octets"),
            "instructions_per_step_mean": round(mean, 1),
            "instructions_per_step_max": round(worst, 1),
            "share_of_period_mean": mean * M4_CPI / M4_CLOCK_HZ / ts,
            "share_of_period_worst": worst * M4_CPI / M4_CLOCK_HZ / ts,
            # the whole firmware between two steps' starts: parsing, the step, the
            # replies (transmission polls the UART), the interrupts
            "whole_firmware_instructions_per_period_mean":
                round(target["instructions_per_period_mean"], 1),
            "whole_firmware_instructions_per_period_max":
                round(target["instructions_per_period_max"], 1),
            "whole_firmware_share_of_period_mean":
                target["instructions_per_period_mean"] * M4_CPI / M4_CLOCK_HZ / ts,
            "whole_firmware_share_of_period_worst":
                target["instructions_per_period_max"] * M4_CPI / M4_CLOCK_HZ / ts,
            # the link at the firmware's baud: one period's frames each way, 8N1
            "link_baud": budget["baud"],
            "link_ms_to_firmware": budget["octets_per_period"]["to_firmware"] * 10e3
                                   / budget["baud"],
            "link_ms_from_firmware": budget["octets_per_period"]["from_firmware"] * 10e3
                                     / budget["baud"],
            "link_fits": budget["fits"],
            "float_sil_bit_for_bit": equal, "max_abs_distance_from_float_sil": distance,
            "c28x_estimate": {"cycles": c28x["cycles"], "us_at_200MHz": c28x["us_at_200MHz"],
                              "share_of_period": c28x["us_at_200MHz"] * 1e-6 / ts}}


CYCLES_SECONDS = 0.3  # of a --cycles run: the trace slows the emulator to its reader's pace
# the PUMA at 1 kHz as it fits a board: the link at 1.5 Mbaud and a quarter of Ts
FITTING = ("--telemetry-every", "20", "--on-target-trajectory", "--baud", "1500000")


def cycles_run(pkg: Path, law: str, tmp: Path, target: str = "cortex-m4-qemu",
               extra: tuple[str, ...] = ("--allow-overrun",), tag: str = "cycles") -> dict:
    """A short pil --cycles run: the whole firmware's and the step's cycles a period."""
    out = tmp / f"{pkg.name}-{law}-{target}-{tag}"
    _hil_run("pil", "--target", target, "--robot", str(pkg), "--scenario",
             SCENARIOS[pkg.name], "--controller", law, "--duration", repr(CYCLES_SECONDS),
             "--cycles", "--figures", "none", *extra, "--out", str(out))
    summary = json.loads((out / "summary.json").read_text())
    c, budget = summary["target"].get("cycles", {}), summary["link"]["budget"]
    if "whole_firmware" not in c:
        return {"error": c.get("error", "no cycle estimate")}
    keep = ("cycles_estimate_mean", "cycles_estimate_p99", "cycles_estimate_max",
            "cycles_bound_max", "share_of_period_estimate_mean",
            "share_of_period_estimate_max", "share_of_period_bound_max",
            "cycles_per_instruction", "instructions_mean")
    return {"options": list(extra), "periods": c["periods"],
            "whole_firmware": {k: c["whole_firmware"][k] for k in keep},
            "step": {k: c["step"][k] for k in keep},
            "top_functions": dict(list(c["whole_firmware"]["cycles_by_function"].items())[:6]),
            "link_baud": budget["baud"], "link_fits": budget["fits"]}


def other_target(pkg: Path, law: str, target: str, tmp: Path) -> dict:
    """The same run on another emulated target: its image, cost and float-SIL match."""
    summary, equal, _ = _board_and_sil(pkg, law, target, 1.0, tmp)
    t = summary["target"]
    return {"ram_octets": t["memory"]["RAM"]["used"],
            "flash_octets": t["memory"]["FLASH"]["used"],
            "stack_bound_octets": t.get("stack_bound_octets"),
            "instructions_per_step_mean": t.get("instructions_per_step_mean"),
            "instructions_per_period_mean": t.get("instructions_per_period_mean"),
            "share_of_period_mean_cpi1": t.get("share_of_period_mean"),
            "part_hz": t.get("part_hz"), "float_sil_bit_for_bit": equal}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "target.json")
    ap.add_argument("--seconds", type=float, default=2.0,
                    help="seconds of each Cortex-M4F run (QEMU: about 100 steps a second)")
    args = ap.parse_args()
    results: dict = {"cortex_m4_assumptions": {"clock_hz": M4_CLOCK_HZ, "cpi": M4_CPI,
                                               "machine": "qemu-system-arm -M mps2-an386",
                                               "icount": "shift=0 (1 instruction = 1 ns)"}}
    for pkg in sorted((ROOT / "generated").iterdir()):
        if not (pkg / "manifest.json").is_file():
            continue
        entry = {}
        if shutil.which("avr-gcc"):
            with tempfile.TemporaryDirectory() as tmp:
                entry["avr_gcc_Os"] = avr(pkg, Path(tmp))
        if shutil.which("clang"):
            entry["clang_msp430"] = msp430(pkg)
        if shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm") and \
                pkg.name in SCENARIOS:
            with tempfile.TemporaryDirectory() as tmp:
                entry["cortex_m4_qemu"] = {law: cortex_m4(pkg, law, args.seconds, Path(tmp))
                                           for law in ("rv", "rvs")}
                for law in ("rv", "rvs"):
                    entry["cortex_m4_qemu"][law]["cycles"] = cycles_run(pkg, law, Path(tmp))
                entry["stm32f405_qemu"] = {"rvs": {
                    **other_target(pkg, "rvs", "stm32f405-qemu", Path(tmp)),
                    "cycles": cycles_run(pkg, "rvs", Path(tmp), "stm32f405-qemu")}}
                entry["cortex_m7_qemu"] = {"rvs": other_target(pkg, "rvs", "cortex-m7-qemu",
                                                               Path(tmp))}
                if pkg.name == "puma560":
                    entry["fits_a_board"] = {"rvs": cycles_run(pkg, "rvs", Path(tmp),
                                                               extra=FITTING, tag="fits")}
            for law, r in entry["cortex_m4_qemu"].items():
                print(f"{pkg.name:8s} {law:3s} M4F: {r['flash_octets']:6d} B flash, "
                      f"{r['ram_octets']:6d} B RAM, stack {r['stack_used_octets']} B "
                      f"(bound {r['stack_bound_octets']} B), "
                      f"{r['instructions_per_step_mean']:.0f} (max "
                      f"{r['instructions_per_step_max']:.0f}) instructions/step = "
                      f"{100 * r['share_of_period_mean']:.2f} % of Ts at 168 MHz; whole "
                      f"firmware {r['whole_firmware_instructions_per_period_mean']:.0f} = "
                      f"{100 * r['whole_firmware_share_of_period_mean']:.1f} %; link "
                      f"{r['link_ms_to_firmware']:.2f} + {r['link_ms_from_firmware']:.2f} ms "
                      f"at {r['link_baud']}; C28x "
                      f"estimate {100 * r['c28x_estimate']['share_of_period']:.2f} %; "
                      f"{'bit for bit' if r['float_sil_bit_for_bit'] else 'not bit for bit'}")
                c = r["cycles"].get("whole_firmware")
                if c:
                    print(f"{pkg.name:8s} {law:3s} M4F cycles: {c['cycles_estimate_mean']:.0f} "
                          f"a period (worst {c['cycles_estimate_max']:.0f}) = "
                          f"{100 * c['share_of_period_estimate_mean']:.1f} % of Ts (worst "
                          f"{100 * c['share_of_period_estimate_max']:.1f} %), CPI "
                          f"{c['cycles_per_instruction']:.2f}")
            fit = entry.get("fits_a_board", {}).get("rvs", {}).get("whole_firmware")
            if fit:
                print(f"{pkg.name:8s} rvs fitting a board ({' '.join(FITTING)}): "
                      f"{100 * fit['share_of_period_estimate_mean']:.1f} % of Ts (worst "
                      f"{100 * fit['share_of_period_estimate_max']:.1f} %), link fits: "
                      f"{entry['fits_a_board']['rvs']['link_fits']}")
        results[pkg.name] = entry
        for rel, f in entry.get("avr_gcc_Os", {}).get("files", {}).items():
            print(f"{pkg.name:8s} {rel:24s} text {f['text']:7d} B  bss {f['bss']:6d} B  max "
                  f"stack {f['max_stack_bytes']:4d} B ({f['max_stack_function']})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
