"""Which of the paper's claims hold in our runs (docs/controllers.md, "What the paper claims").

Each claim is checked from run summaries and logs and reported with its numbers, so a
reader can see why it holds or fails; none is assumed.
"""

from __future__ import annotations

import numpy as np

from contract.task import position_axes

POSITION_OK = 1e-3  # m: a run "converges" when its final position error is below this


def settling_time(t: np.ndarray, pos_err: np.ndarray, level: float) -> float | None:
    """First time after which the position error stays below ``level``."""
    above = np.nonzero(pos_err >= level)[0]
    if len(above) == 0:
        return float(t[0])
    if above[-1] + 1 >= len(t):
        return None
    return float(t[above[-1] + 1])


def _pos_err(summary: dict, log: dict) -> np.ndarray:
    pos = position_axes(summary["task"])
    return np.linalg.norm((log["x"] - log["x_d"])[:, pos], axis=1)


def _mm(metres: float | None) -> str:
    return "-" if metres is None else f"{metres * 1e3:.3f} mm"


PAPER_SECONDS = 10.0  # the paper's runs: its tables sample t = 1..10 s


def _whole(summary: dict) -> bool:
    """A run of the paper's whole 10 s (or one that diverged: a finding at any length),
    with the samples the claims read."""
    if summary["diverged"]["diverged"]:
        return summary.get("final_position_error") is not None
    return summary.get("duration", 0) >= PAPER_SECONDS - 1e-9 and bool(summary["average"]) \
        and summary.get("rms_position_error_5_10") is not None and \
        summary.get("final_position_error") is not None


def check(runs: list[tuple[dict, dict]]) -> list[dict]:
    """Claims as {claim, holds (True/False/None), evidence}."""
    by = {(s["controller"], s["scenario"]): (s, a) for s, a in runs}
    out: list[dict] = []

    def add(claim: str, holds, evidence: str) -> None:
        out.append({"claim": claim, "holds": holds, "evidence": evidence})

    rv, rvs = by.get(("rv", "paper")), by.get(("rvs", "paper"))
    short = [(name, run[0]) for name, run in (("RV", rv), ("RVS", rvs))
             if run and not _whole(run[0])]
    for name, s in short:
        add(f"{name} converges on the paper scenario", None,
            f"the run covers {s.get('simulated', 0):g} s: the paper's claims are checked on "
            f"its whole {PAPER_SECONDS:g} s")
    rv = rv if rv and _whole(rv[0]) else None
    rvs = rvs if rvs and _whole(rvs[0]) else None
    for name, run in (("RV", rv), ("RVS", rvs)):
        if run:
            s = run[0]
            ok = (not s["diverged"]["diverged"]) and s["final_position_error"] < POSITION_OK
            add(f"{name} converges on the paper scenario", ok,
                f"final position error {_mm(s['final_position_error'])}, mean "
                f"{_mm(s['mean_position_error'])} (per-second samples), RMS 5-10 s "
                f"{_mm(s['rms_position_error_5_10'])}")
    if rv and rvs:
        a, b = rv[0]["average"], rvs[0]["average"]
        add("RV tracks better than RVS (lower mean error, Tables 1 and 3)",
            a["position_error"] < b["position_error"],
            f"mean position error RV {a['position_error'] * 1e3:.3f} mm vs RVS "
            f"{b['position_error'] * 1e3:.3f} mm")
        ta, tb = sum(a["torque"]), sum(b["torque"])
        add("RVS uses more torque than RV (Tables 2 and 3)", tb > ta,
            f"sum of mean |tau| RV {ta:.4f} N m vs RVS {tb:.4f} N m")
        e_rv, e_rvs = _pos_err(*rv), _pos_err(*rvs)
        level = 1e-3
        t_rv, t_rvs = settling_time(rv[1]["t"], e_rv, level), settling_time(rvs[1]["t"],
                                                                           e_rvs, level)
        holds = None if t_rvs is None or t_rv is None else t_rvs < t_rv
        add("RVS errors converge faster (Figure 4)", holds,
            f"time to stay below {level * 1e3:g} mm: RV {t_rv if t_rv is None else round(t_rv, 3)}"
            f" s, RVS {t_rvs if t_rvs is None else round(t_rvs, 3)} s")
        cv = [float(np.std(x) / np.mean(x)) for x in
              ([p["position_error"] for p in rv[0]["per_second"]],
               [p["position_error"] for p in rvs[0]["per_second"]])]
        add("RVS errors are more uniform (per-second samples, Table 1)", cv[1] < cv[0],
            f"coefficient of variation of the per-second position error: RV {cv[0]:.2f}, "
            f"RVS {cv[1]:.2f}")
        peak = max(max(rv[0]["max_torque"]), max(rvs[0]["max_torque"]))
        add("Torques of 6-26 N m as in Table 2", peak >= 6.0,
            f"our largest |tau| is {peak:.3f} N m: the 0.5 kg arm needs ~0.4 N m against "
            "gravity, so the paper's torques cannot come from this arm")
    lit = by.get(("rv", "paper-literal"))
    if lit:
        d = lit[0]["diverged"]
        what = (f"diverged at t = {d['time']:.3f} s ({d['reason']})" if d["diverged"]
                else "did not diverge")
        add("The gains as printed (K = 30) work at Ts = 5 ms", not d["diverged"],
            f"paper-literal run {what}")
    return out


def as_text(claims: list[dict]) -> str:
    mark = {True: "holds", False: "does NOT hold", None: "undecided"}
    return "\n".join(f"- [{mark[c['holds']]}] {c['claim']}: {c['evidence']}" for c in claims)
