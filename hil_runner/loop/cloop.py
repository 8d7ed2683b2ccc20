"""The SIL loop in C (``c/sil_loop.c``): the same closed loop as ``pyloop.run`` with no
Python call per period, for runs it covers (compiled plant, no sensor noise or encoder,
a circle or a hold); the numbers are the Python loop's bit for bit, long runs' decimated
logs and whole-run statistics included (tests/runner/loop/test_cloop.py). Anything else runs
in the Python loop.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from contract.task import position_axes

from ..bind import PLANT_SOURCE, Controller, build_library, plant_cflags
from ..bind.controller import controller_prefix
from ..package import Package, RunnerError
from ..scenario import Scenario
from ..scenario.definitions import computed_in_c
from . import record
from .pyloop import Sensors
from .record import Interrupted, Log, Recorder, RunStats, growth_reason, make_log, non_finite_reason

SOURCE = Path(__file__).resolve().parent / "c" / "sil_loop.c"
CHUNK = 2000  # steps per call: progress and Ctrl-C between calls
MAX_DIM = 32


class _Params(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int32), ("m", ctypes.c_int32), ("p", ctypes.c_int32),
                ("nk", ctypes.c_int32), ("axis_i", ctypes.c_int32), ("axis_j", ctypes.c_int32),
                ("cx", ctypes.c_double), ("cy", ctypes.c_double), ("radius", ctypes.c_double),
                ("omega", ctypes.c_double), ("hold", ctypes.POINTER(ctypes.c_double)),
                ("ts", ctypes.c_double), ("stop_position_error", ctypes.c_double),
                ("payload_delta", ctypes.c_double),
                ("torque_limits", ctypes.POINTER(ctypes.c_double)),
                ("position_axes", ctypes.POINTER(ctypes.c_int32)),
                ("n_position_axes", ctypes.c_int32),
                ("state", ctypes.POINTER(ctypes.c_double)),
                ("x", ctypes.POINTER(ctypes.c_double)),
                ("x_dot", ctypes.POINTER(ctypes.c_double)),
                ("err0", ctypes.c_double), ("have_err0", ctypes.c_int32),
                ("k", ctypes.c_int32), ("tau_out", ctypes.POINTER(ctypes.c_double)),
                ("row0", ctypes.c_int32)]


def covers(pkg: Package, scenario: Scenario, duration: float, plant_kind: str,
           measurement_hook=None) -> bool:
    """Whether the C loop runs this run (else the Python loop does). Any ``duration``
    is covered: a long run's log is decimated as the Python loop's is."""
    return (plant_kind == "c" and measurement_hook is None and not Sensors(scenario).active
            and not scenario.plant.unmodeled.engine_only()
            and pkg.n <= MAX_DIM and pkg.m <= MAX_DIM
            and computed_in_c(scenario.trajectory))


def _dp(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def load(pkg: Package, precision: str, build_dir: Path | None = None) -> ctypes.CDLL:
    """The loop built with the package's controller (``precision``) and plant step."""
    suffix = "" if precision == "double" else "_float"
    header = f'"controller{suffix}.h"'
    return ctypes.CDLL(str(build_library(
        pkg, [f"controller{suffix}.c", f"kernels{suffix}.c", "plant_step.c"],
        f"sil_loop_{precision}", build_dir,
        # -O3 (about 8 % faster here): GCC keeps IEEE semantics at any -O without
        # -ffast-math, and the bit-for-bit test against the -O2 builds holds it to that
        extra_cflags=[*plant_cflags(pkg), f"-DCTRL_HEADER={header}",
                      f"-DCTRL={controller_prefix(pkg, precision)}", f"-DMAX_DIM={MAX_DIM}",
                      "-O3"],
        extra_sources=[SOURCE, PLANT_SOURCE])))


def run_c(pkg: Package, scenario: Scenario, controller: Controller, duration: float,
          progress=None, build_dir: Path | None = None, lib: ctypes.CDLL | None = None) -> Log:
    """``pyloop.run`` for a compiled controller and plant, in C (``lib``: from ``load``)."""
    lib = lib or load(pkg, controller.precision, build_dir)
    n, m = pkg.n, pkg.m
    nk, p = len(pkg.a_k_names), len(pkg.a_d_names)
    steps = int(round(duration / scenario.ts))
    tr = scenario.trajectory
    hold = np.zeros(m)
    for i, v in tr.hold.items():
        hold[i] = v
    pos = np.array(position_axes(pkg.manifest["task"]), dtype=np.int32)
    limits = scenario.plant.torque_limits
    lim = np.asarray(limits, dtype=float) if limits is not None else None
    state = np.concatenate([scenario.q0, scenario.q_dot0]).astype(float)
    x, x_dot, tau_out = np.zeros(m), np.zeros(m), np.zeros(n)
    loop_state = _Params(n=n, m=m, p=p, nk=nk, axis_i=tr.axes[0], axis_j=tr.axes[1],
                cx=tr.center[0], cy=tr.center[1], radius=tr.radius, omega=tr.omega,
                hold=_dp(hold), ts=scenario.ts, stop_position_error=scenario.stop_position_error,
                payload_delta=scenario.plant.payload_delta,
                torque_limits=_dp(lim) if lim is not None else None,
                position_axes=pos.ctypes.data_as(ctypes.POINTER(ctypes.c_int32)),
                n_position_axes=len(pos), state=_dp(state), x=_dp(x), x_dot=_dp(x_dot),
                err0=0.0, have_err0=0, k=0, tau_out=_dp(tau_out),
                row0=0)
    if lib.sil_loop_start(ctypes.byref(loop_state)) != 0:
        raise RunnerError(f"the C loop supports at most {MAX_DIM} joints and task "
                          "coordinates, and periods its package's plant_advance takes")
    # a long run logs as loop.run does (head, every stride-th step, a ring of the tail):
    # the C fills one chunk's rows at a time and the recorder keeps what it keeps
    long_run = steps > record.LONG_RUN_STEPS
    rows = CHUNK if long_run else steps
    logs = {"t": np.zeros(rows), "q": np.zeros((rows, n)), "q_dot": np.zeros((rows, n)),
            "x": np.zeros((rows, m)), "x_dot": np.zeros((rows, m)),
            "x_d": np.zeros((rows, m)), "tau": np.zeros((rows, n)),
            "flags": np.zeros(rows, np.uint16), "est": np.zeros((rows, p + nk + n))}
    err_log = np.zeros(rows)
    rec = Recorder(steps, scenario.ts, {k: (v.shape[1:], v.dtype) for k, v in logs.items()}) \
        if long_run else None
    columns = ("t", "q", "q_dot", "x", "x_dot", "x_d", "tau")
    args = [*[_dp(logs[k]) for k in columns],
            logs["flags"].ctypes.data_as(ctypes.POINTER(ctypes.c_uint16)), _dp(logs["est"]),
            _dp(err_log)]
    run = lib.sil_loop_run
    run.restype = ctypes.c_int
    stats = RunStats.of(pkg)
    recorded = 0  # steps counted in the statistics (and, in a long run, recorded)

    def flush() -> None:
        """The whole-run statistics of the steps since the last flush, from the C's own
        position errors; in a long run the recorder keeps what it keeps of their rows."""
        nonlocal recorded
        if loop_state.k == recorded:
            return
        a, b = recorded - loop_state.row0, loop_state.k - loop_state.row0
        if rec is not None:
            rec.add_rows(np.arange(recorded, loop_state.k), {k: v[a:b] for k, v in logs.items()})
        stats.add_rows(logs["t"][a:b], err_log[a:b], logs["tau"][a:b], logs["flags"][a:b])
        recorded = loop_state.k

    diverged, div_time, reason, interrupted, code = False, None, "", "", 0
    try:
        while loop_state.k < steps:
            if rec is not None:
                loop_state.row0 = loop_state.k
            status = run(ctypes.byref(loop_state), controller._ref,
                         min(CHUNK, steps - loop_state.k), *args)
            flush()
            if progress is not None:
                progress(min(CHUNK, steps))
            if status == 1:
                diverged, div_time = True, loop_state.k * scenario.ts
                reason = non_finite_reason(state[:n], state[n:], x, x_dot, tau_out)
                break
            if status == 2:
                diverged, div_time = True, (loop_state.k - 1) * scenario.ts
                reason = growth_reason(float(err_log[loop_state.k - 1 - loop_state.row0]),
                                       loop_state.err0, scenario.stop_position_error)
                break
    except KeyboardInterrupt:
        interrupted, code = "interrupted by SIGINT (Ctrl-C)", 130
    except Interrupted as exc:
        interrupted, code = exc.reason, exc.exit_code
    flush()  # a chunk the interruption arrived after
    done = loop_state.k
    if rec is not None:
        arrays, kept = rec.merged()
        stride = rec.stride
    else:
        arrays, kept, stride = {k: v[:done] for k, v in logs.items()}, np.arange(done), 1
    return make_log(arrays, p, nk, steps=done, diverged=diverged, diverged_time=div_time,
                    diverged_reason=reason, interrupted=interrupted, exit_code=code,
                    step=kept, stride=stride, stats=stats.as_dict())

