"""What ``hil-run excite`` says of its design: a Markdown report (the condition and each
parameter's bound, base circle against the excitation) and a figure of q_d, q_dot_d and
the torque against the spec's limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..package import Package
from .excite import Design, speed_limits
from .excite_check import Tracked


def _num(x: float) -> str:
    return "unexcited" if not np.isfinite(x) else f"{x:.3g}"


def report(pkg: Package, base_name: str, d: Design, tracked: Tracked,
           held: bool = False, failed: str | None = None) -> str:
    tr = d.trajectory
    limits, names = speed_limits(pkg), pkg.joint_names
    fast = int(np.argmax(tracked.top_speed / limits))
    rows = [f"# Excitation of {pkg.name} about scenario {base_name}", "",
            f"A joint-space Fourier series of {tr.harmonics} harmonics of {1 / tr.period:g} "
            f"Hz (period {tr.period:g} s), criterion `{d.criterion}`, SLSQP: "
            f"{d.iterations} iterations ({d.status})"
            + (f"; pulled back to {d.shrunk:.3g} of the optimum's motion to keep within the "
               "limits between design points and for the controller to track"
               if d.shrunk < 1 else "")
            + f". The criterion went from {d.start:.4g} at the first guess to the "
            "optimum's" + (f"; the constraints that held it back: {'; '.join(d.binding)}"
                           if d.binding else "") + ".", "",
            *([f"**The closed-loop check failed**: {failed}. The scenario is written all "
               "the same, at the last amplitudes tried.", ""] if failed else []),
            f"{tracked.controller.upper()} with the base scenario's gains"
            + (", its dynamic estimates held (Gamma_d 0)" if held else "")
            + f", in SIL over its first {tracked.seconds:.4g} s: mean position error "
            f"{1e3 * tracked.mean_error:.3g} mm, "
            f"{tracked.saturated} steps at a torque limit; nearest its velocity limit: "
            f"{names[fast]}, at most {tracked.top_speed[fast]:.3g} (limit "
            f"{limits[fast]:.3g})" + (f"; {tracked.note}" if tracked.note else "") + ".", "",
            "Bounds are the Cramér-Rao bound of each base parameter relative to its spec "
            "value, for unit torque noise (1 N m per joint and sample) at the scenario's "
            "period over one excitation period; for another noise level multiply by it. "
            "The circle repeats over the same time.", "",
            "| | base circle | excitation, tracked | excitation, q_d |", "|---|---|---|---|",
            f"| condition (column-scaled H) | {_num(d.base.condition)} | "
            f"{_num(d.realised.condition)} | {_num(d.designed.condition)} |",
            f"| worst relative bound | {_num(d.base.worst)} | {_num(d.realised.worst)} | "
            f"{_num(d.designed.worst)} |", ""]
    if pkg.n > pkg.m:
        rows += [f"{pkg.name} has {pkg.n} joints for {pkg.m} task coordinates: the "
                 "controllers track x_d = fk(q_d) with the minimum-norm joint motion, not "
                 "q_d itself, so the tracked column is what a run gets.", ""]
    rows += ["| parameter | formula | spec value | bound, circle | bound, excitation | "
             "circle / excitation |", "|---|---|---|---|---|---|"]
    for e, b0, b1 in zip(pkg.manifest["a_d"], d.base.bound, d.realised.bound, strict=True):
        ratio = f"{b0 / b1:.3g}" if np.isfinite(b0) else "∞"
        rows.append(f"| {e['name']} | `{e['formula']}` | {float(e['value']):.6g} | "
                    f"{_num(b0)} | {_num(b1)} | {ratio} |")
    return "\n".join(rows) + "\n"


def figure(pkg: Package, d: Design, path: Path) -> None:
    """q_d, q_dot_d and tau over one period, each against its limit where the spec has
    one (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times, tau = d.times, d.tau
    q, q_dot, _ = d.trajectory.joints(times)
    joints = pkg.manifest["joints"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for ax, data, key, label in ((axes[0], q, "position_limits", "q_d (rad, m)"),
                                 (axes[1], q_dot, "velocity_limit", "q_dot_d (rad/s, m/s)"),
                                 (axes[2], tau, "torque_limit", "tau (N m, N)")):
        for i, j in enumerate(joints):
            line, = ax.plot(times, data[:, i], lw=1.2, label=j["name"])
            lim = j.get(key)
            if lim:
                lo, hi = lim if isinstance(lim, list) else (-lim, lim)
                for v in (lo, hi):
                    ax.axhline(v, color=line.get_color(), ls="--", lw=0.7)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=min(len(joints), 4))
    axes[0].set_title(f"Excitation of {pkg.name}: one period, the spec's limits dashed")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
