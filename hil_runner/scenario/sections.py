"""The readers of a scenario's sections, one each: the header, the trajectory, the
estimates, safety, the plant's limits and options, the gains per law and the initial
state. Each reads its section through the Reader, which gathers located problems."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contract.laws import AUTO, LAW
from contract.located import describe
from contract.manifest import DEFAULT_TS, KINDS, SAFE_MODES
from contract.task import is_pose

from ..package import Package, RunnerError
from .definitions import (
    BIG,
    CONTACT_KEYS,
    CONTROLLERS,
    GAIN_KEYS,
    INITIAL_KEYS,
    MAX_SPIN,
    MAX_STEPS,
    MAX_TURN_PER_PERIOD,
    NOISE_KEYS,
    PROJECTION_KEYS,
    RUN_NAME,
    SAFETY_KEYS,
    SPIN_KEYS,
    TRAJECTORY_KEYS,
    TS_RANGE,
    UNMODELED_KEYS,
    Circle,
    Contact,
    ControllerConfig,
    PlantOptions,
    Unmodeled,
)
from .estimates_file import read_identified
from .fourier import FOURIER_KEYS, Fourier, read_fourier
from .gains import normalised
from .reader import Reader


def read_estimates(r: Reader, key: str, truth: np.ndarray, names: list[str], kinds: list[str],
               pkg: Package | None = None) -> np.ndarray:
    """Initial estimates: {scale: s | [s...]} of the truth, {name: value, ...}, or for
    a_d {file: identified.yaml} (hil-run identify's)."""
    path = ("estimates", key)
    table = r.data.get("estimates")
    v = table.get(key, {"scale": 1.0}) if isinstance(table, dict) else {"scale": 1.0}
    if isinstance(v, dict) and "file" in v and pkg is not None:
        if set(v) != {"file"} or not isinstance(v["file"], str):
            r.error(path, "give {file: FILE} alone (a path, relative to the scenario)")
            return np.full(len(truth), math.nan)
        where = Path(r.chk.filename).parent / v["file"] if r.chk.filename else Path(v["file"])
        try:
            return read_identified(where, pkg, key)
        except RunnerError as exc:
            r.error(path + ("file",), str(exc))
            return np.full(len(truth), math.nan)
    if isinstance(v, dict) and "scale" in v:
        if set(v) != {"scale"}:
            r.error(path, "give either {scale: s} or values per parameter, not both")
            return np.full(len(truth), math.nan)
        s = v["scale"]
        if isinstance(s, list):
            scales = r.vector(s, path + ("scale",), len(truth))
        else:
            scales = np.full(len(truth), r.number(v, "scale", path))
        if np.any(scales <= 0):
            # an estimate of zero (or of the wrong sign) is no estimate: the laws divide
            # by the estimated mass matrix and Jacobian
            r.error(path + ("scale",), "a scale of the truth must be > 0 (the sweep's "
                                       f"{key}_scale must be too)")
        return truth * scales
    if isinstance(v, dict):
        return r.per_parameter(path, names, kinds or names, v)
    r.error(path, f"expected {{scale: s}} or a mapping of names to values, got {describe(v)}")
    return np.full(len(truth), math.nan)


def read_spin(r: Reader, tr: dict, tp: tuple, task: list[str]) -> tuple[np.ndarray, float] | None:
    """trajectory.spin {axis: [ax, ay, az], rate: rad/s} of a pose task, or None."""
    if "spin" not in tr:
        return None
    sp_ = tp + ("spin",)
    if not is_pose(task):
        r.error(sp_, f"turns the tool's orientation, which this task ({', '.join(task)}) "
                     "does not hold: generate the arm with task [x, y, z, rx, ry, rz]")
        return None
    table = r.table(sp_, SPIN_KEYS)
    if not table and isinstance(tr["spin"], dict):
        r.error(sp_, "give axis (a world direction) and rate (rad/s)")
        return None
    axis = r.vector(table.get("axis"), sp_ + ("axis",), 3)
    rate = r.number(table, "rate", sp_, required=True, minimum=-MAX_SPIN, maximum=MAX_SPIN)
    norm = float(np.linalg.norm(axis)) if np.all(np.isfinite(axis)) else math.nan
    if not norm > 1e-9:
        if math.isfinite(norm):
            r.error(sp_ + ("axis",), "the axis has no direction (its length is zero)")
        return None
    return axis / norm, rate


def read_header(r: Reader, path: Path, pkg: Package) -> tuple[str, float, float]:
    """name, ts and duration (and description and robot, checked)."""
    data = r.data
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not RUN_NAME.fullmatch(name) or ".." in name:
        r.error(("name",), f"got {describe(name)}: a run name is a letter or digit, then up to "
                           "63 letters, digits or _ . + - (no '/', no '..': it names the "
                           "folder under runs/)")
    r.chk.text(data.get("description"), ("description",))
    robot = data.get("robot")
    if "robot" in data and robot != pkg.name:
        r.error(("robot",), f"scenario is for {describe(robot)}, the package is '{pkg.name}'")
    ts = r.number(data, "ts", (), DEFAULT_TS, minimum=TS_RANGE[0], maximum=TS_RANGE[1])
    duration = r.number(data, "duration", (), 10.0, minimum=0.0, strict=True)
    if math.isfinite(ts) and math.isfinite(duration) and duration / ts > MAX_STEPS:
        r.error(("duration",), f"{duration:g} s at ts = {ts:g} s is {duration / ts:.3g} steps "
                               f"(at most {MAX_STEPS:.3g}): shorten it or raise ts")
    return name, ts, duration


def read_axes(r: Reader, tr: dict, tp: tuple, task: list[str]) -> list[int]:
    """trajectory.axes: the two task coordinates the circle moves (rows of x)."""
    axes_names = tr.get("axes", task[:2])
    axes = []
    if not isinstance(axes_names, list) or len(axes_names) != 2:
        r.error(tp + ("axes",), f"name two task coordinates (allowed: {', '.join(task)}), got "
                                f"{describe(axes_names)}")
    else:
        for i, a in enumerate(axes_names):
            if isinstance(a, str) and a in task:
                axes.append(task.index(a))
            else:
                r.error(tp + ("axes", i), f"unknown task coordinate {describe(a)} (allowed: "
                                          f"{', '.join(task)})")
        if len(axes) == 2 and axes[0] == axes[1]:
            r.error(tp + ("axes",), "the two axes must differ")
    return axes if len(axes) == 2 else [0, min(1, len(task) - 1)]


def read_trajectory(r: Reader, pkg: Package, ts: float) -> Circle | Fourier:
    """trajectory: a circle in two task coordinates, the others held, a pose task's
    orientation possibly turning (spin); or a joint-space Fourier series (fourier.py)."""
    task, m = list(pkg.manifest["task"]), pkg.m
    tp = ("trajectory",)
    raw = r.data.get("trajectory")
    kind = raw.get("type", "circle") if isinstance(raw, dict) else "circle"
    if kind == "fourier":
        tr = r.table(tp, FOURIER_KEYS, required=True)
        return read_fourier(r, tr, tp, pkg.plant, pkg.n, m, read_axes(r, tr, tp, task), ts,
                            MAX_TURN_PER_PERIOD)
    tr = r.table(tp, TRAJECTORY_KEYS, required=True)
    if kind != "circle":
        r.error(tp + ("type",), f"unknown trajectory type {describe(tr.get('type'))} "
                                "(allowed: circle, fourier)")
    axes = read_axes(r, tr, tp, task)
    hold = {}
    hold_table = r.table(tp + ("hold",), tuple(task))
    for k in hold_table:
        if k in task:
            if task.index(k) in axes:
                r.error(tp + ("hold", k), f"{k} is one of the circle's axes: it moves, it "
                                          "cannot be held too")
                continue
            hold[task.index(k)] = r.number(hold_table, k, tp + ("hold",))
    center = r.vector(tr.get("center"), tp + ("center",), 2) if "center" in tr else None
    if center is None:
        if tr or "trajectory" in r.data:
            r.error(tp + ("center",), "required key is missing")
        center = np.full(2, math.nan)
    omega = r.number(tr, "omega", tp, "pi")
    if math.isfinite(omega) and math.isfinite(ts) and abs(omega) * ts > MAX_TURN_PER_PERIOD:
        r.error(tp + ("omega",), f"{omega:g} rad/s at ts = {ts:g} s turns {abs(omega) * ts:.3g} "
                                 f"rad a period: at most {MAX_TURN_PER_PERIOD} rad (about "
                                 f"{2 * math.pi / MAX_TURN_PER_PERIOD:.0f} periods a turn), or "
                                 "the controller sees a sampled polygon")
    return Circle(axes=(axes[0], axes[1]), center=(center[0], center[1]),
                  radius=r.number(tr, "radius", tp, required=bool(tr), minimum=0.0),
                  omega=omega, hold=hold, m=m,
                  spin=read_spin(r, tr, tp, task), rotations=pkg.plant if "spin" in tr else None)


@dataclass
class Safety:
    safe_mode: str
    cond_max: float
    damping: float
    projection: bool
    a_d_box: tuple[np.ndarray, np.ndarray]
    a_k_box: tuple[np.ndarray, np.ndarray]


def read_safety(r: Reader, A_D: np.ndarray, A_K: np.ndarray) -> Safety:
    """safety: the safe mode, the singularity bound, the damping and the projection box
    (a box around the truth, as a fraction: [truth * lo, truth * hi], sorted for signs)."""
    sp_ = ("safety",)
    safety = r.table(sp_, SAFETY_KEYS)
    safe_mode = safety.get("safe_mode", "gravity")
    if r.chk.choice(safe_mode, sp_ + ("safe_mode",), tuple(SAFE_MODES)) is None:
        safe_mode = "gravity"
    cond_max = r.number(safety, "cond_max", sp_, 1.0e4, minimum=1.0, strict=True)
    damping = r.number(safety, "damping", sp_, 1.0e-3, minimum=0.0, strict=True)
    a_d_box = (np.full(len(A_D), -BIG), np.full(len(A_D), BIG))
    a_k_box = (np.full(len(A_K), -BIG), np.full(len(A_K), BIG))
    projection = "projection" in safety
    if projection:
        box = r.table(sp_ + ("projection",), PROJECTION_KEYS)
        lo = r.number(box, "scale_min", sp_ + ("projection",), 0.1)
        hi = r.number(box, "scale_max", sp_ + ("projection",), 10.0)
        if math.isfinite(lo) and math.isfinite(hi) and lo > hi:
            r.error(sp_ + ("projection",), f"scale_min {lo:g} is above scale_max {hi:g}")
        a_d_box = (np.minimum(A_D * lo, A_D * hi), np.maximum(A_D * lo, A_D * hi))
        a_k_box = (np.minimum(A_K * lo, A_K * hi), np.maximum(A_K * lo, A_K * hi))
    return Safety(safe_mode, cond_max, damping, projection, a_d_box, a_k_box)


def read_torque_limits(r: Reader, pkg: Package, popts: dict) -> tuple[np.ndarray, bool]:
    """plant.torque_limits (the spec's where absent; BIG for none), and whether the
    scenario gave them (then the plant clips at them too)."""
    pp = ("plant",)
    tl = popts.get("torque_limits")
    if tl is None:
        return np.array([BIG if x is None else x for x in pkg.torque_limits], float), False
    tau_max = r.vector(tl, pp + ("torque_limits",), pkg.n)
    if np.any(tau_max <= 0):
        r.error(pp + ("torque_limits",), "torque limits must be > 0 (N m or N)")
    return tau_max, True


@dataclass
class Common:
    """What every law's config shares: the period, estimates, safety and limits."""

    ts: float
    a_d0: np.ndarray
    a_k0: np.ndarray
    safety: Safety
    tau_max: np.ndarray


def gain_tables(r: Reader) -> dict:
    """gains: per law (and the shared defaults gains.K, gains.Gamma_d), or ``auto``."""
    if r.data.get("gains") == "auto":  # every gain of each law with an auto form
        return {name: {**{k: "auto" for k in LAW[name].auto}, **LAW[name].fixed}
                for name in AUTO}
    return r.table(("gains",), (*CONTROLLERS, "K", "Gamma_d"), required=True)


def read_law(r: Reader, pkg: Package, kind: str, gains: dict, law: dict, common: Common,
         pending: dict) -> ControllerConfig:
    """One law's config; a gain in normalised form goes into ``pending`` (a placeholder
    stands in until q0 is known)."""
    gp, g = ("gains",), ("gains", kind)
    n, m, ts, sf = pkg.n, pkg.m, common.ts, common.safety
    names, kinds = pkg.a_d_names, pkg.a_d_kinds

    def gain(key: str, size: int, default, need: str, params=None, kinds_=None):
        # gains.K and gains.Gamma_d are shared defaults; gains.<controller>.* override them
        value, path = (law[key], g + (key,)) if key in law else \
            (gains[key], gp + (key,)) if key in gains else (default, g + (key,))
        form = normalised(r, key, value, path, ts, kind)
        if form is not None:
            pending[key] = form
            return np.eye(size)
        return r.gain(value, path, size, need, params, kinds_)

    reads_alpha = "alpha" in LAW[kind].gains
    alpha_form = normalised(r, "alpha", law.get("alpha"), g + ("alpha",), ts, kind) \
        if reads_alpha else None
    if alpha_form is not None:
        pending["alpha"] = alpha_form
    return ControllerConfig(
        kind=KINDS[kind], safe_mode=SAFE_MODES[sf.safe_mode], projection=int(sf.projection),
        ts=ts,
        alpha=1.0 if alpha_form is not None else
        r.number(law, "alpha", g, 1.0, minimum=0.0, strict=reads_alpha),
        beta=r.number(law, "beta", g, 0.0, minimum=0.0),
        cond_max=sf.cond_max, damping=sf.damping,
        K=gain("K", n, 1.0, "spd"),
        Gamma_k=gain("Gamma_k", len(common.a_k0), 0.0, "psd"),
        Gamma_d=gain("Gamma_d", len(names), 0.0, "psd", names, kinds),
        W=gain("W", m, 1.0, "spd"),
        Kp=gain("Kp", m, 0.0, "psd"),
        Kd=gain("Kd", m, 0.0, "psd"),
        a_d0=common.a_d0, a_k0=common.a_k0, a_d_min=sf.a_d_box[0], a_d_max=sf.a_d_box[1],
        a_k_min=sf.a_k_box[0], a_k_max=sf.a_k_box[1], tau_max=common.tau_max)


def read_gains(r: Reader, pkg: Package, common: Common
           ) -> tuple[dict[str, ControllerConfig], dict[str, dict[str, tuple]]]:
    """gains: one config per law given, and the normalised gains to resolve at q0."""
    gains = gain_tables(r)
    auto = r.data.get("gains") == "auto"
    configs: dict[str, ControllerConfig] = {}
    pending: dict[str, dict[str, tuple]] = {}
    for kind in CONTROLLERS:
        if kind not in gains:
            continue
        law = gains[kind] if auto else r.table(("gains", kind), GAIN_KEYS)
        if not law and not isinstance(gains[kind], dict):
            continue
        pending[kind] = {}
        configs[kind] = read_law(r, pkg, kind, gains, law, common, pending[kind])
    if not configs and "gains" in r.data:
        r.error(("gains",), "no controller gains: give "
                            f"{', '.join(f'gains.{k}' for k in CONTROLLERS[:-1])} and/or "
                            f"gains.{CONTROLLERS[-1]}")
    return configs, pending


def read_plant_options(r: Reader, pkg: Package, popts: dict, tau_max: np.ndarray, given: bool
                   ) -> PlantOptions:
    """plant: sensor noise, encoder counts, the payload's mass, the noise seed."""
    pp = ("plant",)
    noise = {}
    tau_noise = None
    noise_table = r.table(pp + ("noise",), NOISE_KEYS)
    for k in noise_table:
        if k == "tau":  # one number for every joint, or one per joint
            value, at = noise_table[k], pp + ("noise", "tau")
            tau_noise = r.vector(value, at, pkg.n) if isinstance(value, list) else \
                np.full(pkg.n, r.number(noise_table, k, pp + ("noise",), minimum=0.0))
            if np.any(tau_noise < 0):
                r.error(at, "a standard deviation must be >= 0")
        elif k in NOISE_KEYS:
            noise[k] = r.number(noise_table, k, pp + ("noise",), minimum=0.0)
    counts = popts.get("encoder_counts")
    if counts is not None:
        counts = r.chk.integer(counts, pp + ("encoder_counts",), minimum=1, maximum=2**31 - 1)
    payload_delta = 0.0
    if "payload" in popts:
        spec_payload = pkg.manifest.get("payload")
        mass = r.number(popts, "payload", pp, minimum=0.0, maximum=1e5)
        if spec_payload is None:
            r.error(pp + ("payload",), f"{pkg.name}'s spec has no payload point: add "
                                       "`payload:` to its spec and regenerate first")
        elif math.isfinite(mass):
            payload_delta = mass - float(spec_payload["mass"])
    seed = popts.get("seed", 0)
    seed = r.chk.integer(seed, pp + ("seed",), minimum=0, maximum=2**32 - 1) or 0
    return PlantOptions(noise=noise, encoder_counts=counts, tau_noise=tau_noise,
                        torque_limits=tau_max if given else None,
                        seed=seed, payload_delta=payload_delta,
                        unmodeled=read_unmodeled(r, pkg.n))


def _per_joint(r: Reader, table: dict, key: str, path: tuple, n: int, unit: str
               ) -> np.ndarray:
    """One number >= 0 for every joint, or a list of one per joint (0 if absent)."""
    if key not in table:
        return np.zeros(n)
    value, at = table[key], path + (key,)
    v = r.vector(value, at, n) if isinstance(value, list) else \
        np.full(n, r.number(table, key, path, minimum=0.0, maximum=1e6))
    if not np.all(np.isfinite(v)):
        return np.zeros(n)  # the reader said why
    if np.any(v < 0) or np.any(v > 1e6):
        r.error(at, f"must be between 0 and 1e6 ({unit}), one number or one per joint")
    return v


def read_unmodeled(r: Reader, n: int) -> Unmodeled:
    """plant.unmodeled: what the plant adds that the controller's model lacks."""
    up = ("plant", "unmodeled")
    u = r.table(up, UNMODELED_KEYS)
    if not u:
        return Unmodeled()
    stops = False
    if "joint_limits" in u:
        if u["joint_limits"] not in ("stops", "none"):
            r.error(up + ("joint_limits",), "give stops (the spec's position limits "
                                            "enforced) or none")
        stops = u["joint_limits"] == "stops"
    delay = 0
    if "delay" in u:
        delay = r.chk.integer(u["delay"], up + ("delay",), minimum=0, maximum=1000) or 0
    lag = 0.0
    if "actuator_lag" in u:
        lag = r.number(u, "actuator_lag", up, minimum=0.0, maximum=10.0)
        lag = lag if math.isfinite(lag) else 0.0
    contact = None
    if "contact" in u:
        c = r.table(up + ("contact",), CONTACT_KEYS)
        if not isinstance(u["contact"], dict) or "height" not in c:
            r.error(up + ("contact",), "give {height: H} (m, along the axis against "
                                       "gravity; radius: the tool's sphere, 0.01 m)")
        else:
            h = r.number(c, "height", up + ("contact",), minimum=-1e3, maximum=1e3)
            rad = r.number(c, "radius", up + ("contact",), default=0.01, minimum=1e-4,
                           maximum=1.0)
            if math.isfinite(h) and math.isfinite(rad):
                contact = Contact(h, rad)
    return Unmodeled(armature=_per_joint(r, u, "armature", up, n, "kg m^2"),
                     damping=_per_joint(r, u, "damping", up, n, "N m s/rad"),
                     frictionloss=_per_joint(r, u, "frictionloss", up, n, "N m"),
                     stops=stops, delay=delay, actuator_lag=lag, contact=contact)


@dataclass
class Initial:
    q0: np.ndarray | None  # None: by inverse kinematics from q_guess
    q_guess: np.ndarray
    q_dot0: np.ndarray | None  # None: tracking x_dot_d(0)


def read_initial_state(r: Reader, n: int) -> Initial:
    """initial_state: q (or ``ik`` from q_guess) and q_dot (or ``track``)."""
    ip = ("initial_state",)
    init = r.table(ip, INITIAL_KEYS)
    q_init = init.get("q", "ik")
    q_guess = r.vector(init.get("q_guess", [0.1] * n), ip + ("q_guess",), n)
    q0 = None if q_init == "ik" else r.vector(q_init, ip + ("q",), n)
    qd_init = init.get("q_dot", "track")
    q_dot0 = None if qd_init == "track" else r.vector(qd_init, ip + ("q_dot",), n)
    return Initial(q0, q_guess, q_dot0)
