"""Scenario files (scenarios/*.yaml): trajectory, initial state, gains, estimates, plant.

A scenario names base parameters by name or by kind (inertia, gravity, mixed,
friction), never by position, so it means the same thing whatever order a generated
package lists a_d in (docs/controllers.md, "Parameters"). It is read by the same strict
loader as robot specs (``contract.located``): unknown keys at any depth, duplicate
keys, wrong types, numbers out of range, gains that are not symmetric positive
(semi-)definite where the law needs it, and run names that would leave ``runs/`` are
each reported as ``file:line: key.path: what is wrong (allowed: ...)``, all at once.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from contract import located
from contract.located import Checker, InputError, describe
from contract.manifest import KINDS, SAFE_MODES

from . import tuning
from .package import Package, RunnerError
from .task import is_pose, pose_error

CONTROLLERS = tuple(KINDS)
TS_RANGE = (1e-5, 1.0)  # s: 100 kHz to 1 Hz
MAX_STEPS = 20_000_000  # duration / ts: the log of a longer run does not fit in memory
RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")
BIG = 1e30  # "no bound" for the controller's projection box and torque limits

TOP_KEYS = ("name", "description", "robot", "ts", "duration", "trajectory", "initial_state",
            "estimates", "gains", "safety", "plant", "stop")
TRAJECTORY_KEYS = ("type", "axes", "center", "radius", "omega", "hold", "spin")
SPIN_KEYS = ("axis", "rate")
MAX_SPIN = 10.0  # rad/s: the tool's turn rate a pose trajectory may ask for
INITIAL_KEYS = ("q", "q_guess", "q_dot")
SAFETY_KEYS = ("safe_mode", "cond_max", "damping", "projection")
PROJECTION_KEYS = ("scale_min", "scale_max")
PLANT_KEYS = ("torque_limits", "noise", "encoder_counts", "payload", "seed")
NOISE_KEYS = ("q", "q_dot", "x", "x_dot")
GAIN_KEYS = ("alpha", "beta", "K", "Gamma_k", "Gamma_d", "W", "Kp", "Kd")


class ScenarioError(RunnerError):
    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


@dataclass
class ControllerConfig:
    """Mirror of ``<robot>_ctrl_config_t`` (controller.h); matrices are numpy arrays."""

    kind: int
    safe_mode: int
    projection: int
    ts: float
    alpha: float
    beta: float
    cond_max: float
    damping: float
    K: np.ndarray
    Gamma_k: np.ndarray
    Gamma_d: np.ndarray
    W: np.ndarray
    Kp: np.ndarray
    Kd: np.ndarray
    a_d0: np.ndarray
    a_k0: np.ndarray
    a_d_min: np.ndarray
    a_d_max: np.ndarray
    a_k_min: np.ndarray
    a_k_max: np.ndarray
    tau_max: np.ndarray


@dataclass
class Circle:
    """x_d(t): a circle in two task coordinates, the others held (docs/controllers.md)."""

    axes: tuple[int, int]
    center: tuple[float, float]
    radius: float
    omega: float
    hold: dict[int, float]
    m: int
    # pose tasks: the held orientation (the hold's rx, ry, rz) turning at ``rate`` rad/s
    # about the world ``axis``: R_d(t) = exp(rate t [axis]x) R_d(0), w_d = rate axis
    spin: tuple[np.ndarray, float] | None = None
    rotations: Any = None  # plant.py (its rotation_matrix and rotation_vector) for spin

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, x_dot_d, x_ddot_d at time t."""
        x, xd, xdd = np.zeros(self.m), np.zeros(self.m), np.zeros(self.m)
        for i, v in self.hold.items():
            x[i] = v
        (i, j), (cx, cy), r, w = self.axes, self.center, self.radius, self.omega
        c, s = math.cos(w * t), math.sin(w * t)
        x[i], x[j] = cx + r * c, cy + r * s
        xd[i], xd[j] = -r * w * s, r * w * c
        xdd[i], xdd[j] = -r * w * w * c, -r * w * w * s
        if self.spin is not None:
            axis, rate = self.spin
            rot, o = self.rotations, self.m - 3
            x[o:] = rot.rotation_vector(rot.rotation_matrix(rate * t * axis)
                                        @ rot.rotation_matrix(x[o:]))
            xd[o:] = rate * axis
        return x, xd, xdd


@dataclass
class PlantOptions:
    noise: dict[str, float] = field(default_factory=dict)  # std of q, q_dot, x, x_dot
    encoder_counts: int | None = None  # counts per revolution (quantises q)
    torque_limits: np.ndarray | None = None
    seed: int = 0
    payload_delta: float = 0.0  # kg added to the spec's payload (the controller is not told)


@dataclass
class Scenario:
    name: str
    path: Path
    ts: float
    duration: float
    trajectory: Circle
    q0: np.ndarray
    q_dot0: np.ndarray
    configs: dict[str, ControllerConfig]  # per controller kind
    plant: PlantOptions
    stop_position_error: float



class _Reader:
    """A scenario's tables through the shared Checker: every getter reports a located
    problem and returns NaN (or None) so that reading goes on and all are collected."""

    def __init__(self, doc: located.Document):
        self.chk = Checker(doc)
        self.data = doc.data if isinstance(doc.data, dict) else {}

    @property
    def problems(self) -> list[str]:
        return self.chk.problems

    def error(self, path: tuple, message: str) -> None:
        self.chk.error(path, message)

    def table(self, path: tuple, allowed: tuple[str, ...], required: bool = False) -> dict:
        """The mapping at ``path`` (checked for unknown keys), {} if absent or wrong."""
        node = self.data
        for k in path:
            node = node.get(k) if isinstance(node, dict) else None
            if node is None:
                if required:
                    self.error(path, "required key is missing")
                return {}
        checked = self.chk.mapping(node, path, allowed)
        return checked if checked is not None else {}

    def number(self, table: dict, key: str, path: tuple, default: Any = None,
               required: bool = False, **bounds) -> float:
        if key not in table:
            if required:
                self.error(path + (key,), "required key is missing")
                return math.nan
            if default is None:
                return math.nan
        value = table.get(key, default)
        x = self.chk.number(value, path + (key,), angle=True, **bounds)
        return math.nan if x is None else x

    def vector(self, value: Any, path: tuple, size: int) -> np.ndarray:
        v = self.chk.vector(value, path, size, angle=True)
        return np.full(size, math.nan) if v is None else np.array(v)

    def gain(self, value: Any, path: tuple, size: int, need: str,
             names: list[str] | None = None, kinds: list[str] | None = None) -> np.ndarray:
        """A size x size gain: a number (times I), a list (the diagonal), a list of rows,
        or for parameter gains a mapping of names/kinds (the diagonal). ``need``: "spd"
        (symmetric positive definite) or "psd" (symmetric positive semi-definite)."""
        out = np.full((size, size), math.nan)
        allowed = "a number, a list of diagonal entries, a list of rows"
        if isinstance(value, dict) and names is not None:
            out = np.diag(self.per_parameter(path, names, kinds or names, value))
        elif isinstance(value, (int, float, str)) and not isinstance(value, bool):
            x = self.chk.number(value, path, angle=True)
            out = (math.nan if x is None else x) * np.eye(size)
        elif isinstance(value, list) and len(value) == size and \
                all(not isinstance(r, list) for r in value):
            out = np.diag(self.vector(value, path, size))
        elif isinstance(value, list) and len(value) == size and \
                all(isinstance(r, list) and len(r) == size for r in value):
            out = np.array([self.vector(r, path + (i,), size) for i, r in enumerate(value)])
        else:
            extra = ", or a mapping of parameter names/kinds" if names is not None else ""
            self.error(path, f"expected a {size}x{size} gain ({allowed}{extra}), got "
                             f"{describe(value)}")
            return out
        if np.all(np.isfinite(out)) and size:
            if not np.allclose(out, out.T, rtol=1e-9, atol=1e-12):
                self.error(path, "must be symmetric")
            else:
                low = float(np.linalg.eigvalsh(0.5 * (out + out.T)).min())
                if need == "spd" and low <= 0:
                    self.error(path, f"must be positive definite (smallest eigenvalue "
                                     f"{low:.3g})")
                elif need == "psd" and low < -1e-12 * max(1.0, float(np.abs(out).max())):
                    self.error(path, f"must be positive semi-definite: an adaptation gain "
                                     f"cannot be negative (smallest eigenvalue {low:.3g})")
        return out

    def per_parameter(self, path: tuple, names: list[str], kinds: list[str], table: dict
                      ) -> np.ndarray:
        """Values per base parameter from {name: v} and {kind: v} (names win), 'default'."""
        known = set(names) | set(kinds) | {"default"}
        for k in table:
            if k not in known:
                self.error(path + (k,), f"unknown parameter or kind (allowed: "
                                        f"{', '.join(sorted(set(names) | set(kinds)))}, "
                                        "default)")
        out = []
        for name, kind in zip(names, kinds, strict=True):
            key = name if name in table else kind if kind in table else "default"
            if key not in table:
                self.error(path, f"no value for {name} (kind {kind}): give {name}, {kind} or "
                                 "default")
                out.append(math.nan)
            else:
                x = self.chk.number(table[key], path + (key,), angle=True)
                out.append(math.nan if x is None else x)
        return np.array(out)


AUTO_KEYS = {"rv": ("K", "alpha", "Gamma_d", "Gamma_k"),
             "rvs": ("K", "alpha", "Gamma_d", "Gamma_k", "W")}
FORMS = {"K": "bandwidth", "alpha": "fraction", "Gamma_d": "rate", "Gamma_k": "rate",
         "W": None}


def _normalised(r: _Reader, key: str, value: Any, path: tuple, ts: float,
                kind: str = "rv") -> tuple | None:
    """A gain in normalised form (hil_runner.tuning), or None for a plain one:
    ``auto`` or {bandwidth: 1/s} for K, {fraction: f} for alpha, {rate: 1/s} for the
    Gamma's, ``auto`` for W."""
    if key not in FORMS:
        return None
    word = FORMS[key]
    if value == "auto":
        auto = {"K": tuning.AUTO_BANDWIDTH, "alpha": tuning.AUTO_ALPHA.get(kind, 1.0),
                "Gamma_d": tuning.AUTO_RATE_D, "Gamma_k": tuning.AUTO_RATE_K, "W": None}
        x = auto[key]
        if key == "K" and math.isfinite(ts):  # no faster than the period allows
            x = min(x, tuning.MAX_BANDWIDTH_TS / ts)
        return (x, path)
    if word is None or not isinstance(value, dict) or set(value) != {word}:
        return None
    upper = {"bandwidth": None, "fraction": 100.0, "rate": 1e3}[word]
    x = r.chk.number(value[word], path + (word,), minimum=0.0, maximum=upper,
                     strict=word != "rate")
    if x is None:
        return (math.nan, path)
    ring = tuning.MAX_BANDWIDTH_TS / ts if math.isfinite(ts) else math.inf
    if word == "bandwidth" and x > ring:  # one message, with the reason, not two
        r.error(path + (word,), f"{x:g} 1/s: a velocity-loop bandwidth above "
                                f"{tuning.MAX_BANDWIDTH_TS} / Ts = {ring:g} 1/s makes the "
                                "discrete loop ring")
        return (math.nan, path)
    return (x, path)


def _resolve(r: _Reader, pkg: Package, configs: dict, pending: dict, traj, q0: np.ndarray,
             duration: float) -> dict:
    """The normalised gains as matrices, from the model at q0 and along x_d(t); a
    located error where the estimates make that impossible (a singular J or M)."""
    try:
        with np.errstate(all="ignore"):
            return _resolved(r, pkg, configs, pending, traj, q0, duration)
    except np.linalg.LinAlgError as exc:
        problem = f"singular matrix ({exc})"
    except ValueError as exc:
        problem = str(exc)
    first = next((f[1] for forms in pending.values() for f in forms.values()), ("gains",))
    r.error(first, f"the normalised gains cannot be derived at q0 with these estimates: "
                   f"{problem} (a zero or singular estimate?); give the gains as numbers")
    raise ScenarioError(r.problems)


def _resolved(r: _Reader, pkg: Package, configs: dict, pending: dict, traj, q0: np.ndarray,
              duration: float) -> dict:
    from .loop import position_axes  # loop imports this module

    plant = pkg.plant
    rows, m = position_axes(pkg), pkg.m
    # the nominal motion (64 Newton solves) only where an adaptation gain needs it
    nom = tuning.nominal(plant, traj, q0, duration) if any(
        k in forms for forms in pending.values() for k in ("Gamma_d", "Gamma_k")) else None
    out = dict(configs)
    for kind, forms in pending.items():
        if not forms:
            continue
        cfg = configs[kind]
        M = tuning.mass_matrix(plant, q0, cfg.a_d0)
        if np.linalg.eigvalsh(M).min() <= 0:
            r.error(("estimates", "a_d"), "M(q0) of the initial estimates is not positive "
                                          "definite: K cannot be scaled from it")
            raise ScenarioError(r.problems)
        K = tuning.k_of(forms["K"][0], M) if "K" in forms else cfg.K
        bandwidth = forms["K"][0] if "K" in forms else \
            float(np.trace(np.linalg.solve(M, K))) / len(q0)
        W = tuning.w_auto(plant, q0, rows, m) if "W" in forms else cfg.W
        alpha = tuning.alpha_of(kind, forms["alpha"][0], bandwidth, plant, q0, cfg.a_k0, W) \
            if "alpha" in forms else cfg.alpha
        change = {"K": K, "W": W, "alpha": alpha}
        if "Gamma_d" in forms:
            change["Gamma_d"] = tuning.gamma_d_of(forms["Gamma_d"][0], plant, nom, K,
                                                  cfg.a_d0, pkg.a_d_kinds)
        if "Gamma_k" in forms:
            change["Gamma_k"] = tuning.gamma_k_of(kind, forms["Gamma_k"][0], plant, nom,
                                                  alpha, cfg.a_k0, W)
        for name, value in change.items():
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{kind} {name} comes out non-finite")
        out[kind] = replace(cfg, **change)
    return out


def _estimates(r: _Reader, key: str, truth: np.ndarray, names: list[str], kinds: list[str]
               ) -> np.ndarray:
    """Initial estimates: {scale: s | [s...]} of the truth, or {name: value, ...}."""
    path = ("estimates", key)
    table = r.data.get("estimates")
    v = table.get(key, {"scale": 1.0}) if isinstance(table, dict) else {"scale": 1.0}
    if isinstance(v, dict) and "scale" in v:
        if set(v) != {"scale"}:
            r.error(path, "give either {scale: s} or values per parameter, not both")
            return np.full(len(truth), math.nan)
        s = v["scale"]
        if isinstance(s, list):
            return truth * r.vector(s, path + ("scale",), len(truth))
        return truth * r.number(v, "scale", path)
    if isinstance(v, dict):
        return r.per_parameter(path, names, kinds or names, v)
    r.error(path, f"expected {{scale: s}} or a mapping of names to values, got {describe(v)}")
    return np.full(len(truth), math.nan)


def _spin(r: _Reader, tr: dict, tp: tuple, task: list[str]) -> tuple[np.ndarray, float] | None:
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


def _inverse_kinematics(plant, x_target: np.ndarray, q: np.ndarray, iters: int = 100
                        ) -> np.ndarray | None:
    """Newton on f(q; A_K) = x_target from a guess, which picks the branch."""
    with np.errstate(all="ignore"):
        try:
            for _ in range(iters):
                err = pose_error(plant, plant.fk(q), x_target)
                if not np.all(np.isfinite(err)):
                    return None
                if np.linalg.norm(err) < 1e-13:
                    return q
                q = q - np.linalg.lstsq(plant.jacobian(q), err, rcond=None)[0]
            return q if np.linalg.norm(pose_error(plant, plant.fk(q), x_target)) < 1e-9 \
                else None
        except np.linalg.LinAlgError:
            return None


def shipped_scenarios() -> dict[str, Path]:
    """The scenarios installed with hil_runner (package data), by name."""
    folder = resources.files("hil_runner.scenarios")
    return {p.name[:-5]: Path(str(p)) for p in folder.iterdir() if p.name.endswith(".yaml")}


def resolve_scenario(text: str | Path) -> Path:
    """A scenario file: a path that exists, or the name of a shipped one (``paper``)."""
    path = Path(text)
    if path.is_file():
        return path
    shipped = shipped_scenarios()
    name = path.name[:-5] if path.name.endswith(".yaml") else path.name
    if name in shipped and (not path.exists()) and (len(path.parts) == 1 or
                                                    path.parent.name == "scenarios"):
        return shipped[name]
    raise ScenarioError([f"{text}: no such scenario file (shipped scenarios: "
                         f"{', '.join(sorted(shipped))})"])


def load_scenario(path: str | Path, pkg: Package) -> Scenario:
    """Read and check a scenario for ``pkg``; ScenarioError lists every problem."""
    path = Path(path)
    try:
        doc = located.load(path, "scenario")
    except InputError as exc:
        raise ScenarioError(exc.problems) from None
    r = _Reader(doc)
    if r.chk.mapping(doc.data, (), TOP_KEYS) is None:
        raise ScenarioError(r.problems)
    data = r.data
    n, m, plant = pkg.n, pkg.m, pkg.plant

    name = data.get("name", path.stem)
    if not isinstance(name, str) or not RUN_NAME.fullmatch(name) or ".." in name:
        r.error(("name",), f"got {describe(name)}: a run name is a letter or digit, then up to "
                           "63 letters, digits or _ . + - (no '/', no '..': it names the "
                           "folder under runs/)")
    r.chk.text(data.get("description"), ("description",))
    robot = data.get("robot")
    if "robot" in data and robot != pkg.name:
        r.error(("robot",), f"scenario is for {describe(robot)}, the package is '{pkg.name}'")
    ts = r.number(data, "ts", (), 0.005, minimum=TS_RANGE[0], maximum=TS_RANGE[1])
    duration = r.number(data, "duration", (), 10.0, minimum=0.0, strict=True)
    if math.isfinite(ts) and math.isfinite(duration) and duration / ts > MAX_STEPS:
        r.error(("duration",), f"{duration:g} s at ts = {ts:g} s is {duration / ts:.3g} steps "
                               f"(at most {MAX_STEPS:.3g}): shorten it or raise ts")

    task = list(pkg.manifest["task"])
    tp = ("trajectory",)
    tr = r.table(tp, TRAJECTORY_KEYS, required=True)
    if tr.get("type", "circle") != "circle":
        r.error(tp + ("type",), f"unknown trajectory type {describe(tr.get('type'))} "
                                "(allowed: circle)")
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
    if len(axes) != 2:
        axes = [0, min(1, m - 1)]
    hold = {}
    hold_table = r.table(tp + ("hold",), tuple(task))
    for k in hold_table:
        if k in task:
            hold[task.index(k)] = r.number(hold_table, k, tp + ("hold",))
    center = r.vector(tr.get("center"), tp + ("center",), 2) if "center" in tr else None
    if center is None:
        if tr or "trajectory" in data:
            r.error(tp + ("center",), "required key is missing")
        center = np.full(2, math.nan)
    traj = Circle(axes=(axes[0], axes[1]), center=(center[0], center[1]),
                  radius=r.number(tr, "radius", tp, required=bool(tr), minimum=0.0),
                  omega=r.number(tr, "omega", tp, "pi"), hold=hold, m=m,
                  spin=_spin(r, tr, tp, task), rotations=plant if "spin" in tr else None)

    names, kinds = pkg.a_d_names, pkg.a_d_kinds
    A_D, A_K = np.asarray(plant.A_D, float), np.asarray(plant.A_K, float)
    r.table(("estimates",), ("a_d", "a_k"))  # checked for unknown keys; read below
    a_d0 = _estimates(r, "a_d", A_D, names, kinds)
    a_k0 = _estimates(r, "a_k", A_K, pkg.a_k_names, [])

    sp_ = ("safety",)
    safety = r.table(sp_, SAFETY_KEYS)
    safe_mode = safety.get("safe_mode", "gravity")
    if r.chk.choice(safe_mode, sp_ + ("safe_mode",), tuple(SAFE_MODES)) is None:
        safe_mode = "gravity"
    cond_max = r.number(safety, "cond_max", sp_, 1.0e4, minimum=1.0, strict=True)
    damping = r.number(safety, "damping", sp_, 1.0e-3, minimum=0.0, strict=True)
    a_d_min, a_d_max = np.full(len(names), -BIG), np.full(len(names), BIG)
    a_k_min, a_k_max = np.full(len(A_K), -BIG), np.full(len(A_K), BIG)
    projection = "projection" in safety
    if projection:
        box = r.table(sp_ + ("projection",), PROJECTION_KEYS)
        # a box around the truth, as a fraction: [truth * lo, truth * hi] (sorted for signs)
        lo = r.number(box, "scale_min", sp_ + ("projection",), 0.1)
        hi = r.number(box, "scale_max", sp_ + ("projection",), 10.0)
        if math.isfinite(lo) and math.isfinite(hi) and lo > hi:
            r.error(sp_ + ("projection",), f"scale_min {lo:g} is above scale_max {hi:g}")
        a_d_min, a_d_max = np.minimum(A_D * lo, A_D * hi), np.maximum(A_D * lo, A_D * hi)
        a_k_min, a_k_max = np.minimum(A_K * lo, A_K * hi), np.maximum(A_K * lo, A_K * hi)

    pp = ("plant",)
    popts = r.table(pp, PLANT_KEYS)
    limits = pkg.torque_limits
    tl = popts.get("torque_limits")
    if tl is None:
        tau_max = np.array([BIG if x is None else x for x in limits], float)
    else:
        tau_max = r.vector(tl, pp + ("torque_limits",), n)
        if np.any(tau_max <= 0):
            r.error(pp + ("torque_limits",), "torque limits must be > 0 (N m or N)")

    gp = ("gains",)
    if data.get("gains") == "auto":  # every gain of RV and RVS from the model
        gains = {"rv": {k: "auto" for k in AUTO_KEYS["rv"]},
                 "rvs": {k: "auto" for k in AUTO_KEYS["rvs"]}}
        gains["rv"]["beta"] = 0.5
    else:
        gains = r.table(gp, (*CONTROLLERS, "K", "Gamma_d"), required=True)
    configs: dict[str, ControllerConfig] = {}
    pending: dict[str, dict[str, tuple]] = {}  # normalised gains, resolved once q0 is known
    # gains.K and gains.Gamma_d are shared defaults; gains.<controller>.* override them
    for kind in CONTROLLERS:
        if kind not in gains:
            continue
        g = gp + (kind,)
        law = gains[kind] if data.get("gains") == "auto" else r.table(g, GAIN_KEYS)
        if not law and not isinstance(gains[kind], dict):
            continue
        pending[kind] = {}

        def gain(key: str, size: int, default, need: str, params=None, kinds_=None,
                 law=law, g=g, kind=kind):
            value, path = (law[key], g + (key,)) if key in law else \
                (gains[key], gp + (key,)) if key in gains else (default, g + (key,))
            form = _normalised(r, key, value, path, ts, kind)
            if form is not None:
                pending[kind][key] = form
                return np.eye(size)  # a placeholder until q0 is known
            return r.gain(value, path, size, need, params, kinds_)

        alpha_form = _normalised(r, "alpha", law.get("alpha"), g + ("alpha",), ts, kind) \
            if kind != "baseline" else None
        if alpha_form is not None:
            pending[kind]["alpha"] = alpha_form
        configs[kind] = ControllerConfig(
            kind=KINDS[kind], safe_mode=SAFE_MODES[safe_mode], projection=int(projection),
            ts=ts,
            alpha=1.0 if alpha_form is not None else
            r.number(law, "alpha", g, 1.0, minimum=0.0, strict=kind != "baseline"),
            beta=r.number(law, "beta", g, 0.0, minimum=0.0),
            cond_max=cond_max, damping=damping,
            K=gain("K", n, 1.0, "spd"),
            Gamma_k=gain("Gamma_k", len(A_K), 0.0, "psd"),
            Gamma_d=gain("Gamma_d", len(names), 0.0, "psd", names, kinds),
            W=gain("W", m, 1.0, "spd"),
            Kp=gain("Kp", m, 0.0, "psd"),
            Kd=gain("Kd", m, 0.0, "psd"),
            a_d0=a_d0, a_k0=a_k0, a_d_min=a_d_min, a_d_max=a_d_max, a_k_min=a_k_min,
            a_k_max=a_k_max, tau_max=tau_max)
    if not configs and "gains" in data:
        r.error(gp, "no controller gains: give gains.rv, gains.rvs and/or gains.baseline")

    noise = {}
    noise_table = r.table(pp + ("noise",), NOISE_KEYS)
    for k in noise_table:
        if k in NOISE_KEYS:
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
    opts = PlantOptions(noise=noise, encoder_counts=counts,
                        torque_limits=None if tl is None else tau_max,
                        seed=seed, payload_delta=payload_delta)

    ip = ("initial_state",)
    init = r.table(ip, INITIAL_KEYS)
    q_init = init.get("q", "ik")
    q_guess = r.vector(init.get("q_guess", [0.1] * n), ip + ("q_guess",), n)
    q0 = None if q_init == "ik" else r.vector(q_init, ip + ("q",), n)
    qd_init = init.get("q_dot", "track")
    q_dot0 = None if qd_init == "track" else r.vector(qd_init, ip + ("q_dot",), n)
    stop = r.number(r.table(("stop",), ("position_error",)), "position_error", ("stop",), 0.5,
                    minimum=0.0, strict=True)
    if r.problems:
        raise ScenarioError(r.problems)

    x_d0, x_dot_d0, _ = traj(0.0)
    if q0 is None:
        q0 = _inverse_kinematics(plant, x_d0, q_guess)
        if q0 is None:
            r.error(ip + ("q",), f"x_d(0) = {np.round(x_d0, 6).tolist()} is out of reach from "
                                 "q_guess: move the trajectory or give q explicitly")
            raise ScenarioError(r.problems)
    if q_dot0 is None:
        with np.errstate(all="ignore"):
            q_dot0 = np.linalg.lstsq(plant.jacobian(q0), x_dot_d0, rcond=None)[0]
    if any(pending.values()):
        configs = _resolve(r, pkg, configs, pending, traj, q0, duration)
    return Scenario(name=str(name), path=path, ts=ts, duration=duration, trajectory=traj,
                    q0=q0, q_dot0=q_dot0, configs=configs, plant=opts,
                    stop_position_error=stop)
