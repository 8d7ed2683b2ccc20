"""A sweep's plan: which values to vary (``--vary``), every run's values and noise seed
drawn up front, and a scenario with a sample's values in place of its own.

    hil-run sweep --controller rv,rvs --vary payload=0:0.3 --vary alpha=1:30:log \\
        --samples 200 --seed 1 --out runs/payload-alpha

Reproducible by construction: every run's values and its noise seed are drawn up front
from ``--seed`` (``plan``), each run is deterministic, and the table is sorted by
(sample, controller) and holds no timings, so the same seed gives the same table
whether the runs execute in one process, a process pool or on a Dask cluster. RV and
RVS of one sample see the same values (a paired comparison).
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, replace

import numpy as np

from contract.laws import LAW, laws_reading

from ..package import Package, RunnerError
from ..scenario import Scenario

# key: what it sets (docs/sweeps.md); the scale keys multiply the scenario's own value
KEYS = {
    "payload": "payload mass of the plant in kg (the controller is not told)",
    "a_d_scale": "initial dynamic estimate: a_d_hat(0) = scale * a_d (every parameter)",
    "a_k_scale": "initial kinematic estimate: a_k_hat(0) = scale * a_k (every length)",
    "noise_q": "std of the joint position noise (rad or m)",
    "noise_q_dot": "std of the joint velocity noise (rad/s or m/s)",
    "noise_x": "std of the task position noise (m or rad)",
    "noise_x_dot": "std of the task velocity noise (m/s or rad/s)",
    "alpha": "alpha of rv and rvs (1/s), replacing the scenario's",
    "beta": "beta of rv, replacing the scenario's",
    "K_scale": "K = scale * the scenario's K",
    "Gamma_k_scale": "Gamma_k = scale * the scenario's Gamma_k",
    "Gamma_d_scale": "Gamma_d = scale * the scenario's Gamma_d",
    "W_scale": "W = scale * the scenario's W (rvs)",
    # what the model lacks (plant.unmodeled, docs/scenario.md): --plant mujoco, but delay
    "armature": "rotor inertia of every joint, kg m^2 (--plant mujoco)",
    "armature_ratio": "rotor inertia of joint i = ratio * M_ii(q0) (--plant mujoco)",
    "damping": "viscous friction beyond the spec's, N m s/rad, every joint (--plant mujoco)",
    "frictionloss": "dry friction beyond the spec's, N m, every joint (--plant mujoco)",
    "delay": "sensing delay in whole periods (rounded), any plant",
    "actuator_lag": "first-order actuator time constant, s (--plant mujoco)",
}
# the keys that only the MuJoCo plant models
ENGINE_KEYS = ("armature", "armature_ratio", "damping", "frictionloss", "actuator_lag")
UNITS = {"payload": "kg", "noise_q": "rad", "noise_q_dot": "rad/s", "noise_x": "m",
         "noise_x_dot": "m/s", "alpha": "1/s", "beta": "1/s", "armature": "kg m^2",
         "damping": "N m s/rad", "frictionloss": "N m", "delay": "periods",
         "actuator_lag": "s"}  # the scales and ratios have none
NON_NEGATIVE = {"payload", "noise_q", "noise_q_dot", "noise_x", "noise_x_dot", "beta",
                "Gamma_k_scale", "Gamma_d_scale", *ENGINE_KEYS, "delay"}
POSITIVE = {"a_d_scale", "a_k_scale", "alpha", "K_scale", "W_scale"}
MAX_VALUE = 1e9
MAX_RUNS = 1_000_000
MAX_LIST = 1000
NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", re.ASCII)
STATUSES = ("converged", "not converged", "diverged", "rejected", "interrupted")


@dataclass(frozen=True)
class Vary:
    """One ``--vary KEY=RANGE``: a range lo:hi (uniform, or log-uniform with :log) or a
    list of values."""

    key: str
    lo: float | None = None
    hi: float | None = None
    log: bool = False
    values: tuple[float, ...] = ()

    def text(self) -> str:
        if self.values:
            return f"{self.key}={','.join(repr(v) for v in self.values)}"
        return f"{self.key}={self.lo!r}:{self.hi!r}" + (":log" if self.log else "")

    def draw(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` Monte Carlo samples."""
        if self.values:
            return np.asarray(self.values)[rng.integers(0, len(self.values), count)]
        if self.log:
            return np.exp(rng.uniform(math.log(self.lo), math.log(self.hi), count))
        return rng.uniform(self.lo, self.hi, count)

    def grid(self, points: int) -> np.ndarray:
        """The grid values: the list, or ``points`` values spanning the range."""
        if self.values:
            return np.asarray(self.values)
        if self.lo == self.hi:
            return np.asarray([self.lo])
        return np.geomspace(self.lo, self.hi, points) if self.log else \
            np.linspace(self.lo, self.hi, points)


def _number(text: str, where: str) -> float:
    text = text.strip()
    if not NUMBER.fullmatch(text):
        raise RunnerError(f"--vary {where}: {text!r} is not a number (e.g. 0.5, 1e-3)")
    x = float(text)
    if not math.isfinite(x) or abs(x) > MAX_VALUE:
        raise RunnerError(f"--vary {where}: {text} is out of range (|x| <= {MAX_VALUE:g})")
    return x


def parse_vary(text: str) -> Vary:
    """``KEY=LO:HI``, ``KEY=LO:HI:log``, ``KEY=V1,V2,...`` or ``KEY=V``."""
    key, eq, rest = text.partition("=")
    key = key.strip()
    shown = text if len(text) <= 80 and text.isprintable() else repr(text[:80])
    if not text.isprintable():
        raise RunnerError(f"--vary {shown}: control characters or line breaks in the value")
    if not eq or not rest.strip():
        raise RunnerError(f"--vary {shown}: expected KEY=LO:HI, KEY=LO:HI:log or "
                          "KEY=V1,V2,... (e.g. payload=0:0.3)")
    if key not in KEYS:
        raise RunnerError(f"--vary {shown}: unknown key (allowed: {', '.join(KEYS)})")
    rest = rest.strip()
    if ":" in rest:
        parts = rest.split(":")
        log = len(parts) == 3 and parts[2].strip() == "log"
        if len(parts) not in (2, 3) or (len(parts) == 3 and not log):
            raise RunnerError(f"--vary {shown}: a range is LO:HI or LO:HI:log")
        lo, hi = _number(parts[0], key), _number(parts[1], key)
        if lo > hi:
            raise RunnerError(f"--vary {shown}: LO {lo:g} is above HI {hi:g}")
        if log and lo <= 0:
            raise RunnerError(f"--vary {shown}: a log range needs LO > 0")
        v = Vary(key, lo, hi, log)
        values = (lo, hi)
    else:
        items = rest.split(",")
        if len(items) > MAX_LIST:
            raise RunnerError(f"--vary {key}: at most {MAX_LIST} values")
        values = tuple(_number(t, key) for t in items)
        v = Vary(key, values=values)
    low = min(values)
    if key in POSITIVE and low <= 0:
        raise RunnerError(f"--vary {shown}: {key} must be > 0 ({KEYS[key]})")
    if key in NON_NEGATIVE and low < 0:
        raise RunnerError(f"--vary {shown}: {key} must be >= 0 ({KEYS[key]})")
    return v


def plan(varies: list[Vary], mode: str, samples: int, points: int, seed: int,
         controllers: list[str]) -> list[tuple[int, dict[str, float], int]]:
    """(sample, values, noise seed) for every sample: Monte Carlo (``samples`` draws) or
    the full grid (every combination of the keys' grid values)."""
    keys = [v.key for v in varies]
    if len(set(keys)) != len(keys):
        twice = sorted({k for k in keys if keys.count(k) > 1})
        raise RunnerError(f"--vary {', '.join(twice)} given more than once")
    rng = np.random.default_rng(seed)
    if mode == "grid":
        axes = [v.grid(points) for v in varies]
        count = math.prod(len(a) for a in axes)
        if count * len(controllers) > MAX_RUNS:
            raise RunnerError(f"the grid has {count} points x {len(controllers)} controllers, "
                              f"more than {MAX_RUNS} runs: use fewer --points or values")
        combos = [dict(zip(keys, (float(x) for x in c), strict=True))
                  for c in itertools.product(*axes)]
    else:
        if samples * len(controllers) > MAX_RUNS:
            raise RunnerError(f"--samples {samples} x {len(controllers)} controllers is more "
                              f"than {MAX_RUNS} runs")
        draws = {v.key: v.draw(rng, samples) for v in varies}
        combos = [{k: float(draws[k][i]) for k in keys} for i in range(samples)]
    # one noise seed per sample, independent of the values drawn above
    seeds = np.random.SeedSequence(seed).generate_state(len(combos), dtype=np.uint32)
    return [(i, c, int(s)) for i, (c, s) in enumerate(zip(combos, seeds, strict=True))]


def check_keys(pkg: Package, varies: list[Vary], controllers: list[str],
               plant: str = "c") -> None:
    """The keys this package, these controllers and this plant can take."""
    engine = [v.key for v in varies if v.key in ENGINE_KEYS]
    if engine and plant != "mujoco":
        raise RunnerError(f"--vary {engine[0]}: only the MuJoCo plant models it: add "
                          "--plant mujoco (pip install 'manipgen[mujoco]')")
    for v in varies:
        if v.key == "delay" and max(v.values or (v.hi,)) > 1000:
            raise RunnerError("--vary delay: at most 1000 periods")
    if any(v.key == "payload" for v in varies) and not pkg.manifest.get("payload"):
        raise RunnerError(f"--vary payload: {pkg.name}'s spec has no payload point: add "
                          "`payload:` to its spec and regenerate first")
    readers = laws_reading("W")
    if any(v.key == "W_scale" for v in varies) and not set(readers) & set(controllers):
        raise RunnerError(f"--vary W_scale: W is a gain of {', '.join(readers)} only; add "
                          f"{readers[0]} to --controller")


def apply(pkg: Package, sc: Scenario, values: dict[str, float], seed: int) -> Scenario:
    """The scenario with a sample's values in place of its own (docs/sweeps.md)."""
    A_D, A_K = np.asarray(pkg.plant.A_D, float), np.asarray(pkg.plant.A_K, float)
    noise = dict(sc.plant.noise)
    plant = replace(sc.plant, seed=seed, noise=noise)
    for key, v in values.items():
        if key == "payload":
            plant = replace(plant, payload_delta=v - float(pkg.manifest["payload"]["mass"]))
        elif key.startswith("noise_"):
            noise[key[len("noise_"):]] = v
    plant = replace(plant, unmodeled=_unmodeled(pkg, sc, values))
    configs = {}
    for kind, cfg in sc.configs.items():
        change = {}
        for key, v in values.items():
            if key == "a_d_scale":
                change["a_d0"] = A_D * v
            elif key == "a_k_scale":
                change["a_k0"] = A_K * v
            elif key in ("alpha", "beta"):
                if key in LAW[kind].gains:
                    change[key] = v
            elif key.endswith("_scale") and key[:-6] in ("K", "Gamma_k", "Gamma_d", "W"):
                name = key[:-6]
                change[name] = getattr(cfg, name) * v
        configs[kind] = replace(cfg, **change)
    return replace(sc, plant=plant, configs=configs)


def _unmodeled(pkg: Package, sc: Scenario, values: dict[str, float]):
    """The scenario's plant.unmodeled with a sample's values in place of its own."""
    u, change = sc.plant.unmodeled, {}
    for key in ("armature", "damping", "frictionloss"):
        if key in values:
            change[key] = np.full(pkg.n, values[key])
    if "armature_ratio" in values:  # a share of each joint's own inertia at the start
        M0 = np.asarray(pkg.plant.mass_matrix(sc.q0), float)
        change["armature"] = values["armature_ratio"] * np.diag(M0)
    if "delay" in values:
        change["delay"] = int(round(values["delay"]))
    if "actuator_lag" in values:
        change["actuator_lag"] = values["actuator_lag"]
    return replace(u, **change) if change else u


def columns(keys: list[str]) -> list[str]:
    return ["sample", "controller", *keys, "seed", "status", "converged", "diverged",
            "diverged_time", "final_position_error", "final_orientation_error",
            "mean_position_error",
            "max_position_error", "max_torque", "fault_steps", "loop"]
