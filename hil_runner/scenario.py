"""Scenario files (scenarios/*.yaml): trajectory, initial state, gains, estimates, plant.

A scenario names base parameters by name or by kind (inertia, gravity, mixed,
friction), never by position, so it means the same thing whatever order a generated
package lists a_d in (CONTROLLERS.md, "Parameters"). Every mistake is reported as
``file:line: key.path: what is wrong (allowed: ...)``, all at once.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .package import Package, RunnerError

CONTROLLERS = ("rv", "rvs", "baseline")


class ScenarioError(RunnerError):
    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))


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
    """x_d(t): a circle in two task coordinates, the others held (CONTROLLERS.md)."""

    axes: tuple[int, int]
    center: tuple[float, float]
    radius: float
    omega: float
    hold: dict[int, float]
    m: int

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
    faults: dict = field(default_factory=dict)  # injected faults (tests, PIL)


_ANGLE = re.compile(r"^\s*(-?)\s*(\d*\.?\d*)\s*\*?\s*pi\s*(?:/\s*(\d+(?:\.\d*)?))?\s*$")


def _number(v, where: str, problems: list[str]) -> float:
    """A finite number, or an angle written as 'pi/2', '-pi', '0.5*pi', '90deg'."""
    if isinstance(v, bool):
        problems.append(f"{where}: expected a number, got {v!r}")
        return math.nan
    if isinstance(v, (int, float)):
        if not math.isfinite(v):
            problems.append(f"{where}: must be finite, got {v!r}")
        return float(v)
    if isinstance(v, str):
        s = v.strip()
        try:  # YAML 1.1 reads 1.0e4 (no exponent sign) as a string
            x = float(s)
            if math.isfinite(x):
                return x
        except ValueError:
            pass
        if s.endswith("deg"):
            try:
                return math.radians(float(s[:-3]))
            except ValueError:
                pass
        m = _ANGLE.match(s)
        if m:
            sign = -1.0 if m.group(1) else 1.0
            k = float(m.group(2)) if m.group(2) not in ("", ".") else 1.0
            d = float(m.group(3)) if m.group(3) else 1.0
            return sign * k * math.pi / d
    problems.append(f"{where}: expected a number (or an angle like pi/2, 90deg), got {v!r}")
    return math.nan


def _lines(text: str) -> dict[tuple, int]:
    """Key path -> 1-based line, for located messages."""
    out: dict[tuple, int] = {}

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                p = path + (k.value,)
                out[p] = k.start_mark.line + 1
                walk(v, p)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                out[path + (i,)] = v.start_mark.line + 1
                walk(v, path + (i,))

    try:
        walk(yaml.compose(text), ())
    except yaml.YAMLError:
        pass
    return out


class _Reader:
    """Typed access to the YAML tree that records located problems instead of raising."""

    def __init__(self, path: Path, data: dict, lines: dict[tuple, int]):
        self.path, self.data, self.lines = path, data, lines
        self.problems: list[str] = []

    def where(self, keys: tuple) -> str:
        line = None
        for cut in range(len(keys), 0, -1):
            line = self.lines.get(keys[:cut])
            if line:
                break
        dotted = ".".join(str(k) for k in keys) or "(top)"
        return f"{self.path}:{line or 1}: {dotted}"

    def get(self, keys: tuple, default=None, required: bool = False):
        node = self.data
        for k in keys:
            if not isinstance(node, dict) or k not in node:
                if required:
                    self.problems.append(f"{self.where(keys)}: missing (required)")
                return default
            node = node[k]
        return node

    def number(self, keys: tuple, default=None, positive: bool = False,
               required: bool = False) -> float:
        v = self.get(keys, default, required)
        if v is None:
            return math.nan
        x = _number(v, self.where(keys), self.problems)
        if positive and math.isfinite(x) and x <= 0:
            self.problems.append(f"{self.where(keys)}: must be > 0, got {v!r}")
        return x

    def vector(self, keys: tuple, length: int, default=None, required: bool = False
               ) -> np.ndarray:
        v = self.get(keys, default, required)
        if v is None:
            return np.full(length, math.nan)
        if not isinstance(v, list) or len(v) != length:
            self.problems.append(f"{self.where(keys)}: expected a list of {length} numbers, "
                                 f"got {v!r}")
            return np.full(length, math.nan)
        return np.array([_number(x, self.where(keys + (i,)), self.problems)
                         for i, x in enumerate(v)])

    def matrix(self, keys: tuple, size: int, default=None, names: list[str] | None = None,
               kinds: list[str] | None = None, spd: bool = True) -> np.ndarray:
        """A size x size gain: scalar (times I), list (diagonal), list of lists (full),
        or for parameter gains a mapping of names/kinds (diagonal)."""
        v = self.get(keys, default)
        where = self.where(keys)
        allowed = "a number, a list of diagonal entries, a list of rows"
        out = np.full((size, size), math.nan)
        if isinstance(v, dict) and names is not None:
            diag = self.per_parameter(keys, names, kinds or [], v)
            out = np.diag(diag)
        elif isinstance(v, (int, float, str)) and not isinstance(v, bool):
            out = _number(v, where, self.problems) * np.eye(size)
        elif isinstance(v, list) and len(v) == size and all(not isinstance(r, list) for r in v):
            out = np.diag([_number(x, f"{where}[{i}]", self.problems) for i, x in enumerate(v)])
        elif isinstance(v, list) and len(v) == size and all(isinstance(r, list) and len(r) == size
                                                            for r in v):
            out = np.array([[_number(x, f"{where}[{i}][{j}]", self.problems)
                             for j, x in enumerate(r)] for i, r in enumerate(v)])
        else:
            extra = ", or a mapping of parameter names/kinds" if names is not None else ""
            self.problems.append(f"{where}: expected a {size}x{size} gain (allowed: {allowed}"
                                 f"{extra}), got {v!r}")
            return out
        if spd and np.all(np.isfinite(out)):
            sym = np.allclose(out, out.T, rtol=1e-9, atol=1e-12)
            if not sym or np.linalg.eigvalsh(0.5 * (out + out.T)).min() <= 0:
                self.problems.append(f"{where}: must be symmetric positive definite")
        return out

    def per_parameter(self, keys: tuple, names: list[str], kinds: list[str], table: dict
                      ) -> np.ndarray:
        """Values per base parameter from {name: v} and {kind: v} (names win), 'default'."""
        known = set(names) | set(kinds) | {"default"}
        for k in table:
            if k not in known:
                self.problems.append(f"{self.where(keys + (k,))}: unknown parameter or kind "
                                     f"(allowed: {', '.join(sorted(set(names) | set(kinds)))}"
                                     ", default)")
        out = []
        for name, kind in zip(names, kinds, strict=True):
            key = name if name in table else kind if kind in table else "default"
            if key not in table:
                self.problems.append(f"{self.where(keys)}: no value for {name} (kind {kind}): "
                                     f"give {name}, {kind} or default")
                out.append(math.nan)
            else:
                out.append(_number(table[key], self.where(keys + (key,)), self.problems))
        return np.array(out)


def _estimates(r: _Reader, key: str, truth: np.ndarray, names: list[str], kinds: list[str]
               ) -> np.ndarray:
    """Initial estimates: {scale: s | [s...]} of the truth, or {name: value, ...}."""
    v = r.get(("estimates", key), {"scale": 1.0})
    if isinstance(v, dict) and set(v) == {"scale"}:
        s = v["scale"]
        if isinstance(s, list):
            return truth * r.vector(("estimates", key, "scale"), len(truth))
        return truth * r.number(("estimates", key, "scale"))
    if isinstance(v, dict):
        return r.per_parameter(("estimates", key), names, kinds or names, v)
    r.problems.append(f"{r.where(('estimates', key))}: expected {{scale: s}} or a mapping of "
                      f"names to values, got {v!r}")
    return np.full(len(truth), math.nan)


def _inverse_kinematics(plant, x_target: np.ndarray, q: np.ndarray, iters: int = 100
                        ) -> np.ndarray | None:
    """Newton on f(q; A_K) = x_target from a guess, which picks the branch."""
    for _ in range(iters):
        err = plant.fk(q) - x_target
        if np.linalg.norm(err) < 1e-13:
            return q
        q = q - np.linalg.lstsq(plant.jacobian(q), err, rcond=None)[0]
    return q if np.linalg.norm(plant.fk(q) - x_target) < 1e-9 else None


def load_scenario(path: str | Path, pkg: Package) -> Scenario:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError([f"{path}: cannot read the scenario ({exc.strerror})"]) from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError([f"{path}: not valid YAML: {exc}"]) from exc
    if not isinstance(data, dict):
        raise ScenarioError([f"{path}:1: expected a mapping of scenario keys"])
    r = _Reader(path, data, _lines(text))
    allowed = {"name", "description", "robot", "ts", "duration", "trajectory",
               "initial_state", "estimates", "gains", "safety", "plant", "stop", "faults"}
    for k in data:
        if k not in allowed:
            r.problems.append(f"{r.where((k,))}: unknown key (allowed: "
                              f"{', '.join(sorted(allowed))})")
    n, m, plant = pkg.n, pkg.m, pkg.plant
    robot = r.get(("robot",))
    if robot is not None and robot != pkg.name:
        r.problems.append(f"{r.where(('robot',))}: scenario is for {robot!r}, the package is "
                          f"{pkg.name!r}")
    ts = r.number(("ts",), 0.005, positive=True)
    duration = r.number(("duration",), 10.0, positive=True)

    task = list(pkg.manifest["task"])
    tr = r.get(("trajectory",), {}, required=True) or {}
    axes_names = tr.get("axes", task[:2]) if isinstance(tr, dict) else task[:2]
    axes = []
    for a in axes_names if isinstance(axes_names, list) else []:
        if a in task:
            axes.append(task.index(a))
        else:
            r.problems.append(f"{r.where(('trajectory', 'axes'))}: unknown task coordinate "
                              f"{a!r} (allowed: {', '.join(task)})")
    if len(axes) != 2:
        axes = [0, 1]
        if not r.problems:
            r.problems.append(f"{r.where(('trajectory', 'axes'))}: name two task coordinates")
    if isinstance(tr, dict) and tr.get("type", "circle") != "circle":
        r.problems.append(f"{r.where(('trajectory', 'type'))}: unknown trajectory type "
                          f"{tr.get('type')!r} (allowed: circle)")
    hold = {}
    for k in r.get(("trajectory", "hold"), {}) or {}:
        if k not in task:
            r.problems.append(f"{r.where(('trajectory', 'hold', k))}: unknown task coordinate "
                              f"(allowed: {', '.join(task)})")
        else:
            hold[task.index(k)] = r.number(("trajectory", "hold", k))
    center = r.vector(("trajectory", "center"), 2, required=True)
    traj = Circle(axes=(axes[0], axes[1]), center=(center[0], center[1]),
                  radius=r.number(("trajectory", "radius"), required=True),
                  omega=r.number(("trajectory", "omega"), "pi"), hold=hold, m=m)

    names, kinds = pkg.a_d_names, pkg.a_d_kinds
    A_D, A_K = np.asarray(plant.A_D, float), np.asarray(plant.A_K, float)
    a_d0 = _estimates(r, "a_d", A_D, names, kinds)
    a_k0 = _estimates(r, "a_k", A_K, pkg.a_k_names, [])

    safety = ("safety",)
    safe_mode = r.get(safety + ("safe_mode",), "gravity")
    if safe_mode not in ("zero", "gravity"):
        r.problems.append(f"{r.where(safety + ('safe_mode',))}: unknown safe mode "
                          f"{safe_mode!r} (allowed: zero, gravity)")
    cond_max = r.number(safety + ("cond_max",), 1.0e4, positive=True)
    damping = r.number(safety + ("damping",), 1.0e-3, positive=True)
    bounds = r.get(safety + ("projection",), None)
    big = 1e30
    a_d_min, a_d_max = np.full(len(names), -big), np.full(len(names), big)
    a_k_min, a_k_max = np.full(len(A_K), -big), np.full(len(A_K), big)
    if bounds is not None:
        # a box around the truth, as a fraction: [truth * lo, truth * hi] (sorted for signs)
        lo = r.number(safety + ("projection", "scale_min"), 0.1)
        hi = r.number(safety + ("projection", "scale_max"), 10.0)
        a_d_min, a_d_max = np.minimum(A_D * lo, A_D * hi), np.maximum(A_D * lo, A_D * hi)
        a_k_min, a_k_max = np.minimum(A_K * lo, A_K * hi), np.maximum(A_K * lo, A_K * hi)
    limits = pkg.torque_limits
    tl = r.get(("plant", "torque_limits"), None)
    tau_max = (np.array([big if x is None else x for x in limits], float) if tl is None
               else r.vector(("plant", "torque_limits"), n))

    configs: dict[str, ControllerConfig] = {}
    for key in r.get(("gains",), {}) or {}:
        if key not in (*CONTROLLERS, "K", "Gamma_d"):
            r.problems.append(f"{r.where(('gains', key))}: unknown key (allowed: K, Gamma_d "
                              "shared by all; rv, rvs, baseline)")
    # gains.K and gains.Gamma_d are shared defaults; gains.<controller>.* override them
    for kind in CONTROLLERS:
        g = ("gains", kind)
        if r.get(g) is None:
            continue
        configs[kind] = ControllerConfig(
            kind={"rv": 0, "rvs": 1, "baseline": 2}[kind],
            safe_mode={"zero": 0, "gravity": 1}.get(safe_mode, 1),
            projection=int(bounds is not None), ts=ts,
            alpha=r.number(g + ("alpha",), 1.0, positive=kind != "baseline"),
            beta=r.number(g + ("beta",), 0.0),
            cond_max=cond_max, damping=damping,
            K=r.matrix(g + ("K",), n, r.get(("gains", "K"), 1.0)),
            Gamma_k=r.matrix(g + ("Gamma_k",), len(A_K), 0.0, spd=False),
            Gamma_d=r.matrix(g + ("Gamma_d",), len(names), r.get(("gains", "Gamma_d"), 0.0),
                             names=names, kinds=kinds, spd=False),
            W=r.matrix(g + ("W",), m, 1.0),
            Kp=r.matrix(g + ("Kp",), m, 0.0, spd=False),
            Kd=r.matrix(g + ("Kd",), m, 0.0, spd=False),
            a_d0=a_d0, a_k0=a_k0, a_d_min=a_d_min, a_d_max=a_d_max, a_k_min=a_k_min,
            a_k_max=a_k_max, tau_max=tau_max)
        for key in r.get(g, {}) or {}:
            if key not in ("alpha", "beta", "K", "Gamma_k", "Gamma_d", "W", "Kp", "Kd"):
                r.problems.append(f"{r.where(g + (key,))}: unknown gain (allowed: alpha, "
                                  "beta, K, Gamma_k, Gamma_d, W, Kp, Kd)")
    if not configs:
        r.problems.append(f"{r.where(('gains',))}: no controller gains: give gains.rv, "
                          "gains.rvs and/or gains.baseline")

    noise = {}
    for k in r.get(("plant", "noise"), {}) or {}:
        if k not in ("q", "q_dot", "x", "x_dot"):
            r.problems.append(f"{r.where(('plant', 'noise', k))}: unknown signal (allowed: q, "
                              "q_dot, x, x_dot)")
        else:
            noise[k] = r.number(("plant", "noise", k))
    counts = r.get(("plant", "encoder_counts"), None)
    if counts is not None and (not isinstance(counts, int) or counts <= 0):
        r.problems.append(f"{r.where(('plant', 'encoder_counts'))}: expected a positive "
                          f"integer (counts per revolution), got {counts!r}")
        counts = None
    payload_delta = 0.0
    if r.get(("plant", "payload")) is not None:
        spec_payload = pkg.manifest.get("payload")
        mass = r.number(("plant", "payload"))
        if spec_payload is None:
            r.problems.append(f"{r.where(('plant', 'payload'))}: {pkg.name}'s spec has no "
                              "payload point: add `payload:` to robots/<name>.yaml first")
        elif math.isfinite(mass) and mass < 0:
            r.problems.append(f"{r.where(('plant', 'payload'))}: a mass in kg >= 0, got "
                              f"{mass!r}")
        elif math.isfinite(mass):
            payload_delta = mass - float(spec_payload["mass"])
    opts = PlantOptions(noise=noise, encoder_counts=counts,
                        torque_limits=None if tl is None else tau_max,
                        seed=int(r.get(("plant", "seed"), 0)), payload_delta=payload_delta)

    if r.problems:
        raise ScenarioError(r.problems)

    x_d0, x_dot_d0, _ = traj(0.0)
    q_init = r.get(("initial_state", "q"), "ik")
    if q_init == "ik":
        guess = r.vector(("initial_state", "q_guess"), n, [0.1] * n)
        q0 = _inverse_kinematics(plant, x_d0, guess)
        if q0 is None:
            raise ScenarioError([f"{r.where(('initial_state', 'q'))}: x_d(0) = "
                                 f"{np.round(x_d0, 6).tolist()} is out of reach from "
                                 f"q_guess: move the trajectory or give q explicitly"])
    else:
        q0 = r.vector(("initial_state", "q"), n)
    qd_init = r.get(("initial_state", "q_dot"), "track")
    if qd_init == "track":
        q_dot0 = np.linalg.lstsq(plant.jacobian(q0), x_dot_d0, rcond=None)[0]
    else:
        q_dot0 = r.vector(("initial_state", "q_dot"), n)
    stop = r.number(("stop", "position_error"), 0.5, positive=True)
    if r.problems:
        raise ScenarioError(r.problems)
    return Scenario(name=str(data.get("name", path.stem)), path=path, ts=ts, duration=duration,
                    trajectory=traj, q0=q0, q_dot0=q_dot0, configs=configs, plant=opts,
                    stop_position_error=stop, faults=dict(data.get("faults", {}) or {}))
