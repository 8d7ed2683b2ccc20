"""A sweep's runs, executed: one job per (sample, controller), in this process, a pool
of local processes or on a Dask cluster, each a call of ``hil_runner.runs.run`` (the C
loop where it covers the run) whose table row holds no timing.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contract.task import position_axes

from ..package import RunnerError, load_package
from ..report.metrics import summarise
from ..runs import Builds, run, truth
from ..scenario import load_scenario
from .plan import apply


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
    keep: str = ""  # a folder to keep the run's own folder in (--keep-runs), or ""
    # a pose package's run converged only with its final orientation error under this
    # (rad) too; position tasks have none
    orientation_tolerance: float = math.inf
    plant: str = "c"  # the plant kind (hil_runner.runs.PLANTS)


_CACHE: dict[tuple, tuple] = {}


def prepare(job: Job):
    """Package, scenario and the compiled pieces (controller, C loop), once per worker
    process (the CLI calls it first, so the libraries are built before the workers
    start)."""
    key = (job.robot, job.scenario, job.precision, job.build_dir, job.plant)
    if key not in _CACHE:
        pkg = load_package(job.robot)
        sc = load_scenario(job.scenario, pkg)
        builds = Builds(Path(job.build_dir))
        builds.controller(pkg, job.precision)
        builds.c_loop(pkg, job.precision)
        # the plant of the scenario as written: a missing engine or a package without
        # its MuJoCo model stops the sweep here, before any worker starts
        builds.plant(pkg, sc, job.plant)
        _CACHE[key] = (pkg, sc, builds)
    return _CACHE[key]


def run_one(job: Job) -> dict:
    """One run of the sweep: its table row (no timings: the table is reproducible)."""
    pkg, base, builds = prepare(job)
    values = dict(job.values)
    sc = apply(pkg, base, values, job.seed)
    row = {"sample": job.sample, "controller": job.controller, **values, "seed": job.seed}
    ctrl = builds.controller(pkg, job.precision)
    if ctrl.init(sc.configs[job.controller]):
        return {**row, **_empty(), "status": "rejected"}
    ran = run(pkg, sc, ctrl, job.duration, plant=job.plant, builds=builds)
    log = ran.log
    s = summarise(pkg, sc, log, job.controller, "sil", job.precision, duration=job.duration)
    arr = log.arrays()
    if job.keep:
        keep_run(Path(job.keep) / run_name(job), {**s, "truth": truth(pkg)}, arr, row)
    pos = position_axes(pkg.manifest["task"])
    pos_err = np.linalg.norm((arr["x"] - arr["x_d"])[:, pos], axis=1) if len(arr["t"]) \
        else np.zeros(0)
    final = s["final_position_error"]
    diverged = bool(s["diverged"]["diverged"])
    turn = s.get("final_orientation_error")
    converged = not diverged and final is not None and final < job.tolerance and \
        (turn is None or turn < job.orientation_tolerance)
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
            "loop": ran.loop}


def run_name(job: Job) -> str:
    """A kept run's folder under the sweep's runs/: its sample and controller."""
    return f"{job.sample:05d}-{job.controller}"


def keep_run(folder: Path, summary: dict, arrays: dict[str, np.ndarray], row: dict) -> None:
    """One run's folder as ``hil-run sil`` writes it, less the tables and figures:
    summary.json (with the sweep's values and seed) and log.npz, which identify and
    the other readers of run folders take. Written beside and renamed into place, so
    a folder there is whole."""
    from ..report.output import save_json

    tmp = folder.with_name(f".{folder.name}.tmp-{os.getpid()}")
    tmp.mkdir(parents=True)
    np.savez_compressed(tmp / "log.npz", **arrays)
    save_json(tmp / "summary.json", {**summary, "sweep": row})
    os.replace(tmp, folder)


def _nan(x) -> float:
    return math.nan if x is None else float(x)


def _empty() -> dict:
    return {"converged": False, "diverged": False, "diverged_time": math.nan,
            "final_position_error": math.nan, "final_orientation_error": math.nan,
            "mean_position_error": math.nan,
            "max_position_error": math.nan, "max_torque": math.nan, "fault_steps": 0,
            "loop": ""}


_STOP = None  # in a worker: the sweep's event "start no more runs"


def _quiet_worker(parent: int, stop=None) -> None:
    """Ctrl-C is the parent's to handle: it cancels what is left and writes the rest; a
    worker whose sweep was killed dies with it (it worked through the queue, orphaned).
    ``stop``: set by the parent when the sweep is interrupted."""
    import signal

    from ..children import die_with_parent

    global _STOP
    _STOP = stop
    die_with_parent(parent)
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
        ctx = mp.get_context("spawn")
        stop = ctx.Event()
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_quiet_worker,
                                 initargs=(os.getpid(), stop)) as pool:
            size = max(1, min(64, len(jobs) // (8 * workers)))
            chunks = [jobs[i:i + size] for i in range(0, len(jobs), size)]
            futures = [pool.submit(run_many, c) for c in chunks]
            done = set()
            try:
                for fut in as_completed(futures):
                    done.add(fut)
                    for row in fut.result():
                        on_row(row)
            except BaseException:
                _wind_down(futures, done, stop, on_row)
                raise


def _wind_down(futures: list, done: set, stop, on_row) -> None:
    """An interrupted sweep: no worker starts another run, the chunks not started are
    cancelled, and the rows of the runs that finished in the running chunks are kept
    (a chunk returns what it ran as soon as it sees ``stop``, within one run), so that
    every finished run, and every folder --keep-runs wrote, is in the table."""
    stop.set()
    for f in futures:
        f.cancel()
    try:
        for f in futures:
            if f in done or f.cancelled():
                continue
            try:
                rows = f.result()
            except Exception:  # noqa: BLE001 - a chunk that failed has no rows to keep
                continue
            for row in rows:
                on_row(row)
    except KeyboardInterrupt:  # a second Ctrl-C: stop waiting, keep what came
        pass


def run_many(jobs: list[Job]) -> list[dict]:
    """The rows of a chunk's runs, in a worker; at most the ones run before the sweep
    was interrupted."""
    rows = []
    for job in jobs:
        if _STOP is not None and _STOP.is_set():
            break
        rows.append(run_one(job))
    return rows


SCHEDULER = re.compile(r"((tcp|tls|ws|wss|ucx)://)?[A-Za-z0-9_.\-\[\]:]+:\d{1,5}", re.ASCII)


def check_scheduler(address: str) -> None:
    """A Dask scheduler address: [tcp|tls|ws|wss|ucx://]host:port."""
    if not SCHEDULER.fullmatch(address) or int(address.rsplit(":", 1)[1]) > 65535:
        shown = address if len(address) <= 80 and address.isprintable() else repr(address[:80])
        raise RunnerError(f"--scheduler {shown}: expected a Dask scheduler address such as "
                          "tcp://10.0.0.5:8786 (what `dask scheduler` prints)")


HANDSHAKE_TIMEOUT = 10.0  # s for the scheduler to say who it is


def _identity(address: str, timeout: float | None = None) -> dict:
    """The scheduler's answer to Dask's ``identity`` request, within ``timeout``: what
    listens at ``address`` must speak Dask's protocol (an HTTP server, or one sending
    bytes of its own, never answers in it, and a Client would wait on it forever)."""
    import asyncio

    from distributed.comm import connect

    timeout = HANDSHAKE_TIMEOUT if timeout is None else timeout

    async def ask() -> dict:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    return asyncio.run(ask())


def check_is_scheduler(address: str) -> None:
    """RunnerError unless a Dask scheduler answers at ``address``."""
    fix = ("start one with `dask scheduler` and workers with `dask worker ADDRESS`, or "
           "leave out --scheduler to run in local processes")
    try:
        reply = _identity(address)
    except ImportError:
        raise RunnerError("--scheduler needs Dask distributed: pip install "
                          "'manipgen[sweep]'") from None
    except (OSError, TimeoutError, ConnectionError) as exc:
        why = str(exc) or f"nothing answered Dask's handshake in {HANDSHAKE_TIMEOUT:g} s: " \
            "not a Dask scheduler?"
        raise RunnerError(f"cannot reach a Dask scheduler at {address} ({why}): {fix}") \
            from None
    except Exception as exc:  # noqa: BLE001 - whatever garbage came back: not Dask
        raise RunnerError(f"{address} is not a Dask scheduler (its answer: "
                          f"{type(exc).__name__}): {fix}") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise RunnerError(f"{address} is not a Dask scheduler (it answered "
                          f"{str(reply)[:80]!r}): {fix}")


def _execute_dask(jobs: list[Job], address: str, on_row) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise RunnerError("--scheduler needs Dask distributed: pip install "
                          "'manipgen[sweep]'") from None
    check_is_scheduler(address)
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


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else os.cpu_count() or 1)
