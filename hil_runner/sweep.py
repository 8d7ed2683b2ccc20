"""Robustness sweeps: many SIL runs of one scenario with some of its numbers varied
(payload, estimate errors, sensor noise, gains), in local processes or on a Dask
cluster, one table row per run.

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
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .package import Package, RunnerError
from .scenario import Scenario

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
}
UNITS = {"payload": "kg", "noise_q": "rad", "noise_q_dot": "rad/s", "noise_x": "m",
         "noise_x_dot": "m/s", "alpha": "1/s", "beta": "1/s"}  # the scales are ratios
NON_NEGATIVE = {"payload", "noise_q", "noise_q_dot", "noise_x", "noise_x_dot", "beta",
                "Gamma_k_scale", "Gamma_d_scale"}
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


@dataclass(frozen=True)
class Job:
    """One run of a sweep: everything a worker needs, picklable (paths are absolute)."""

    sample: int
    controller: str
    values: tuple[tuple[str, float], ...]
    seed: int
    robot: str
    scenario: str
    precision: str
    duration: float
    tolerance: float
    build_dir: str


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


def check_keys(pkg: Package, varies: list[Vary], controllers: list[str]) -> None:
    """The keys this package and these controllers can take."""
    if any(v.key == "payload" for v in varies) and not pkg.manifest.get("payload"):
        raise RunnerError(f"--vary payload: {pkg.name}'s spec has no payload point: add "
                          "`payload:` to its spec and regenerate first")
    if any(v.key == "W_scale" for v in varies) and "rvs" not in controllers:
        raise RunnerError("--vary W_scale: W is a gain of rvs only; add rvs to --controller")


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
    configs = {}
    for kind, cfg in sc.configs.items():
        change = {}
        for key, v in values.items():
            if key == "a_d_scale":
                change["a_d0"] = A_D * v
            elif key == "a_k_scale":
                change["a_k0"] = A_K * v
            elif key == "alpha" and kind != "baseline":
                change["alpha"] = v
            elif key == "beta" and kind == "rv":
                change["beta"] = v
            elif key.endswith("_scale") and key[:-6] in ("K", "Gamma_k", "Gamma_d", "W"):
                name = key[:-6]
                change[name] = getattr(cfg, name) * v
        configs[kind] = replace(cfg, **change)
    return replace(sc, plant=plant, configs=configs)


_CACHE: dict[tuple, tuple] = {}


def prepare(job: Job):
    """Package, scenario, controller and C loop, once per worker process (the CLI calls
    it first, so the libraries are built before the workers start)."""
    key = (job.robot, job.scenario, job.precision, job.build_dir)
    if key not in _CACHE:
        from .clib import Controller
        from .cloop import load
        from .package import load_package
        from .scenario import load_scenario

        pkg = load_package(job.robot)
        sc = load_scenario(job.scenario, pkg)
        build = Path(job.build_dir)
        _CACHE[key] = (pkg, sc, Controller(pkg, job.precision, build),
                       load(pkg, job.precision, build), build)
    return _CACHE[key]


_PLANTS: dict[tuple, object] = {}


def _plant_step(pkg: Package, build: Path):
    """The compiled plant step for the runs the C loop does not cover (sensor noise),
    bound once per worker process; each run sets its own payload."""
    key = (str(pkg.path), str(build))
    if key not in _PLANTS:
        from .clib import PlantStep

        _PLANTS[key] = PlantStep(pkg, build)
    return _PLANTS[key]


def run_one(job: Job) -> dict:
    """One run of the sweep: its table row (no timings: the table is reproducible)."""
    from .cloop import covers, run_c
    from .loop import position_axes, run
    from .metrics import summarise

    pkg, base, ctrl, lib, build = prepare(job)
    values = dict(job.values)
    sc = apply(pkg, base, values, job.seed)
    row = {"sample": job.sample, "controller": job.controller, **values, "seed": job.seed}
    if ctrl.init(sc.configs[job.controller]):
        return {**row, **_empty(), "status": "rejected"}
    in_c = covers(pkg, sc, job.duration, "c")
    if in_c:
        log = run_c(pkg, sc, ctrl, job.duration, lib=lib)
    else:  # sensor noise: the Python loop, with the compiled plant step bound once
        plant = _plant_step(pkg, build)
        plant.payload_delta = sc.plant.payload_delta
        log = run(pkg, sc, ctrl, plant, job.duration)
    s = summarise(pkg, sc, log, job.controller, "sil", job.precision, duration=job.duration)
    arr = log.arrays()
    pos = position_axes(pkg)
    pos_err = np.linalg.norm((arr["x"] - arr["x_d"])[:, pos], axis=1) if len(arr["t"]) \
        else np.zeros(0)
    final = s["final_position_error"]
    diverged = bool(s["diverged"]["diverged"])
    converged = not diverged and final is not None and final < job.tolerance
    status = "diverged" if diverged else "converged" if converged else "not converged"
    max_torque = s["max_torque"]
    return {**row, "status": status, "converged": converged, "diverged": diverged,
            "diverged_time": s["diverged"]["time"] if diverged else math.nan,
            "final_position_error": math.nan if final is None else final,
            # pose packages: the angle of log(R R_d^T) at the end (NaN for position tasks)
            "final_orientation_error": _nan(s.get("final_orientation_error")),
            "mean_position_error": _nan(s["mean_position_error"]),
            "max_position_error": float(pos_err.max()) if len(pos_err) else math.nan,
            "max_torque": float(max(max_torque)) if max_torque else math.nan,
            "fault_steps": int(sum(f["steps"] for f in s["faults"].values())),
            "loop": "c" if in_c else "python"}


def _nan(x) -> float:
    return math.nan if x is None else float(x)


def _empty() -> dict:
    return {"converged": False, "diverged": False, "diverged_time": math.nan,
            "final_position_error": math.nan, "final_orientation_error": math.nan,
            "mean_position_error": math.nan,
            "max_position_error": math.nan, "max_torque": math.nan, "fault_steps": 0,
            "loop": ""}


def _quiet_worker() -> None:
    """Ctrl-C is the parent's to handle: it cancels what is left and writes the rest."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def execute(jobs: list[Job], workers: int, scheduler: str | None, on_row) -> None:
    """Run every job, calling ``on_row(row)`` as each finishes (in completion order).

    ``scheduler``: a Dask scheduler address (``tcp://host:8786``, or a
    ``distributed.LocalCluster``'s); else ``workers`` local processes (1: this one)."""
    if scheduler:
        _execute_dask(jobs, scheduler, on_row)
    elif workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            on_row(run_one(job))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawn: a fresh interpreter per worker, not a fork of one holding ctypes handles
        # and BLAS threads; chunks of jobs amortise the inter-process round trip
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"),
                                 initializer=_quiet_worker) as pool:
            size = max(1, min(64, len(jobs) // (8 * workers)))
            chunks = [jobs[i:i + size] for i in range(0, len(jobs), size)]
            futures = [pool.submit(run_many, c) for c in chunks]
            try:
                for fut in as_completed(futures):
                    for row in fut.result():
                        on_row(row)
            except BaseException:
                for f in futures:
                    f.cancel()
                raise


def run_many(jobs: list[Job]) -> list[dict]:
    return [run_one(j) for j in jobs]


SCHEDULER = re.compile(r"((tcp|tls|ws|wss|ucx)://)?[A-Za-z0-9_.\-\[\]:]+:\d{1,5}", re.ASCII)


def check_scheduler(address: str) -> None:
    """A Dask scheduler address: [tcp|tls|ws|wss|ucx://]host:port."""
    if not SCHEDULER.fullmatch(address) or int(address.rsplit(":", 1)[1]) > 65535:
        shown = address if len(address) <= 80 and address.isprintable() else repr(address[:80])
        raise RunnerError(f"--scheduler {shown}: expected a Dask scheduler address such as "
                          "tcp://10.0.0.5:8786 (what `dask scheduler` prints)")


def _execute_dask(jobs: list[Job], address: str, on_row) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise RunnerError("--scheduler needs Dask distributed: pip install "
                          "'manipgen[sweep]'") from None
    try:
        client = Client(address, timeout=10, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise RunnerError(f"cannot reach the Dask scheduler at {address} ({exc}): start one "
                          "with `dask scheduler` and workers with `dask worker ADDRESS`, or "
                          "leave out --scheduler to run in local processes") from None
    futures = []
    try:
        size = max(1, min(64, len(jobs) // 64))
        chunks = [jobs[i:i + size] for i in range(0, len(jobs), size)]
        futures = client.map(run_many, chunks, pure=False)
        with client.as_current():
            for fut in as_completed(futures):
                for row in fut.result():
                    on_row(row)
    finally:
        for f in futures:
            f.cancel()
        client.close()


def columns(keys: list[str]) -> list[str]:
    return ["sample", "controller", *keys, "seed", "status", "converged", "diverged",
            "diverged_time", "final_position_error", "final_orientation_error",
            "mean_position_error",
            "max_position_error", "max_torque", "fault_steps", "loop"]


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else os.cpu_count() or 1)
