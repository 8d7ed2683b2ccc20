"""The closed loop in Python: a controller stepped every Ts against a plant under a
zero-order hold.

One loop serves SIL (controller via ctypes), PIL and HIL (controller behind a link):
anything with ``step(t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d) -> (tau, flags)``
and ``snapshot() -> [a_d_hat, a_k_hat, s]`` is a controller; anything with
``plant(state, tau) -> (state_next, x, x_dot)`` over the period it was built for, and
``plant.sense(state) -> (state, x, x_dot)``, is a plant. The loop stops cleanly on
divergence (non-finite state, or the position error grown past the scenario's bound)
and on interruptions (SIGINT, SIGTERM, a lost link), and returns what it simulated.
``hil_runner.runs.run`` chooses between this loop and the C loop (``cloop``).
"""

from __future__ import annotations

import inspect
import math
from collections import deque
from collections.abc import Callable

import numpy as np

from contract.integration import RK4
from contract.task import position_axes

from ..bind.substeps import ZERO_STEP, plant_integration
from ..package import Package, RunnerError
from ..scenario import Scenario
from .record import (
    PLANT_SIGNALS,
    SENSED,
    Interrupted,
    Log,
    Recorder,
    RunStats,
    growth_reason,
    make_log,
    non_finite_reason,
)

STOP_STIFFNESS = 0.5  # a stop's natural frequency times the substep (RK4 holds it well)


class PythonPlant:
    """plant.py's step and sensors over one period ``ts`` (bound when built): the
    readable reference path, with the method and substeps of ``plant_integration``.
    What the model lacks, as the MuJoCo plant holds it (plant.unmodeled): ``armature``,
    rotor inertia per joint added to M; ``damping``, viscous friction beyond the spec's;
    ``stops``, each limited joint held at its position limits by a critically damped
    spring-damper (``stop_torque``); ``lag``, a first-order actuator."""

    def __init__(self, pkg: Package, ts: float, payload_delta: float = 0.0,
                 armature: np.ndarray | None = None, lag: float = 0.0,
                 damping: np.ndarray | None = None, stops: bool = False):
        self.plant, self.ts, self.payload_delta = pkg.plant, ts, payload_delta
        self.integration = plant_integration(pkg, ts)
        self.damping = None if damping is None or not np.any(damping) else \
            np.broadcast_to(np.asarray(damping, float), (pkg.n,)).copy()
        limits = [j["position_limits"] for j in pkg.manifest["joints"]] if stops else []
        self.limits = None if not any(limits) else (
            np.array([lim[0] if lim else -np.inf for lim in limits], float),
            np.array([lim[1] if lim else np.inf for lim in limits], float))
        self.armature = None if armature is None or not np.any(armature) else \
            np.asarray(armature, float)
        self.lag = float(lag)
        if self.lag > 0:  # the torque now changes within a step: RK4 in steps of T / 4
            order, steps = self.integration
            self.integration = (4, max(steps, math.ceil(ts / min(RK4.max_step, lag / 4))))
        self.applied = np.zeros(pkg.n)  # the lagging actuator's torque (its filter state)
        order, steps = self.integration
        self.omega_stop = STOP_STIFFNESS * steps / ts  # rad/s: the stops' frequency
        takes = inspect.signature(pkg.plant.step).parameters
        for name, given in (("armature", self.armature is not None),
                            ("torque", self.lag > 0),
                            ("external", self.damping is not None or self.limits is not None)):
            if given and name not in takes:
                raise RunnerError(f"{pkg.path}/plant.py takes no {name} (made before "
                                  "codegen's plant.py did): regenerate the package")

    def _step(self, state, tau, h: float, integration: tuple[int, int]):
        p = self.plant
        order, substeps = integration
        extra = {} if self.armature is None else {"armature": self.armature}
        if self.damping is not None or self.limits is not None:
            extra["external"] = self.external
        if self.lag > 0 and h > 0:
            # the filter d a/dt = (tau - a) / T solved exactly over the period: the
            # torque each Runge-Kutta stage sees, the state carried to the next period
            a0, u, T = self.applied, np.asarray(tau, float), self.lag
            extra["torque"] = lambda t: u + (a0 - u) * math.exp(-t / T)
            self.applied = u + (a0 - u) * math.exp(-h / T)
        nxt = p.step(state, tau, h, substeps=substeps, payload_delta=self.payload_delta,
                     order=order, **extra)
        q, qd = nxt[: p.N], nxt[p.N:]
        return nxt, p.fk(q), p.jacobian(q) @ qd

    def external(self, q, qd, M):
        """The joint torque of what the model lacks: the extra damping, and the stops."""
        out = np.zeros_like(q) if self.damping is None else -self.damping * qd
        if self.limits is not None:
            out = out + stop_torque(q, qd, np.diagonal(M, axis1=-2, axis2=-1),
                                    *self.limits, self.omega_stop)
        return out

    def __call__(self, state, tau):
        """state after one period under constant tau, and the task x, x_dot there."""
        return self._step(state, tau, self.ts, self.integration)

    def sense(self, state):
        """x, x_dot of ``state`` (through a step of length zero, as the C plant)."""
        return self._step(state, np.zeros(self.plant.N), 0.0, ZERO_STEP)


def stop_torque(q, qd, m, lo, hi, omega):
    """A joint past a limit is pushed back by a critically damped spring-damper, one
    sided (it pushes, never pulls): tau = -m (omega^2 e + 2 omega qd), e the depth past
    the limit, m the joint's own inertia M_ii(q), none while it is within its limits.
    So a stop behaves alike on a wrist and a shoulder: a second-order return at
    ``omega`` (docs/scenario.md, plant.unmodeled.joint_limits)."""
    above, below = q - hi, q - lo
    past = np.where(above > 0, above, np.where(below < 0, below, 0.0))
    push = -m * (omega * omega * past + 2.0 * omega * qd)
    # one sided: a joint leaving the stop is not held back by the damper
    return np.where(past > 0, np.minimum(push, 0.0), np.where(past < 0,
                                                             np.maximum(push, 0.0), 0.0))


class Sensors:
    """Measurement model: true values, plus Gaussian noise and encoder quantisation,
    read ``plant.unmodeled.delay`` whole periods late (a sensing delay: the controller
    at step k reads what was measured at step k - delay, the first sample before)."""

    def __init__(self, scenario: Scenario):
        opts = scenario.plant
        self.delay = opts.unmodeled.delay
        self.history: deque = deque(maxlen=self.delay + 1)
        self.noise = opts.noise
        self.rng = np.random.default_rng(opts.seed)
        self.quantum = 2 * math.pi / opts.encoder_counts if opts.encoder_counts else None
        self.tau_noise = opts.tau_noise if opts.tau_noise is not None and \
            np.any(opts.tau_noise > 0) else None
        self.active = bool(self.quantum or any(self.noise.values())
                           or self.tau_noise is not None or self.delay)

    def torque(self, tau: np.ndarray) -> np.ndarray:
        """What a torque sensor reads of the applied ``tau``."""
        if self.tau_noise is None:
            return tau
        return tau + self.rng.normal(0.0, 1.0, tau.shape) * self.tau_noise

    def __call__(self, q, q_dot, x, x_dot):
        if self.quantum:
            q = np.round(q / self.quantum) * self.quantum
        read = (q, q_dot, x, x_dot)
        if self.noise:
            out = []
            for name, v in (("q", q), ("q_dot", q_dot), ("x", x), ("x_dot", x_dot)):
                std = self.noise.get(name, 0.0)
                out.append(v + self.rng.normal(0.0, std, v.shape) if std else v)
            read = tuple(out)
        if not self.delay:
            return read
        self.history.append(tuple(np.array(v, float) for v in read))
        return self.history[0]


def _columns(pkg: Package, sensors: Sensors, signals_of: list[str]) -> dict:
    """The log's columns: (shape of a row, dtype) by name."""
    n, m = pkg.n, pkg.m
    est = len(pkg.a_d_names) + len(pkg.a_k_names) + n
    sizes = {"t": ((), float), "q": ((n,), float), "q_dot": ((n,), float),
             "x": ((m,), float), "x_dot": ((m,), float), "x_d": ((m,), float),
             "tau": ((n,), float), "flags": ((), np.uint16), "est": ((est,), float)}
    if sensors.active:  # what the sensors read beside the truth (identify reads these)
        sizes.update({f"{k}_sensed": ((n,), float) for k in SENSED})
    sizes.update({k: ((), float) for k in signals_of})
    return sizes


def _has_contact(scenario: Scenario) -> bool:
    return scenario.plant.unmodeled.contact is not None


def run(pkg: Package, scenario: Scenario, controller, plant: Callable, duration: float,
        progress: Callable[[int], None] | None = None,
        measurement_hook: Callable | None = None) -> Log:
    """Run ``duration`` seconds; ``measurement_hook(k, signals) -> signals`` injects faults.

    The run ends early, and the log keeps everything up to there, on divergence (a
    non-finite state or torque: the last row is then the last finite state; or the
    position error grown past ``stop.position_error`` beyond its value at t = 0), and on
    an interruption (SIGINT, SIGTERM, a lost link: ``Interrupted``)."""
    n = pkg.n
    ts = scenario.ts
    steps = int(round(duration / ts))
    nk, p = len(pkg.a_k_names), len(pkg.a_d_names)
    sensors = Sensors(scenario)
    # a plant's own signals (the MuJoCo plant's table contact), recorded per row
    signals_of = [k for k in PLANT_SIGNALS if getattr(plant, k, None) is not None
                  and _has_contact(scenario)]
    rec = Recorder(steps, ts, _columns(pkg, sensors, signals_of))
    stats = RunStats.of(pkg)
    pos = position_axes(pkg.manifest["task"])
    state = np.concatenate([scenario.q0, scenario.q_dot0])
    _, x, x_dot = plant.sense(state)  # the sensors at t = 0
    torque_limits = scenario.plant.torque_limits
    diverged, div_time, reason, interrupted, code = False, None, "", "", 0
    err0 = None
    done = 0
    full = rec.stride == 1 and not rec.tail  # every step kept: write rows in place
    main = rec.main
    T, Q, QD, X, XD, XDES = main["t"], main["q"], main["q_dot"], main["x"], main["x_dot"], \
        main["x_d"]
    TAU, FLAGS, EST = main["tau"], main["flags"], main["est"]
    sensed = sensors.active
    try:
        for k in range(steps):
            t = k * ts
            q, q_dot = state[:n], state[n:]
            x_d, x_dot_d, x_ddot_d = scenario.trajectory(t)
            meas = sensors(q, q_dot, x, x_dot) if sensors.active else (q, q_dot, x, x_dot)
            signals = (t, *meas, x_d, x_dot_d, x_ddot_d)
            if measurement_hook is not None:
                signals = measurement_hook(k, signals)
            tau, flags = controller.step(*signals)
            if torque_limits is not None:  # the actuator's own limit, whatever the controller
                tau = np.clip(tau, -torque_limits, torque_limits)
            # one scalar test per step: a sum is finite only if every term is
            if not math.isfinite(float(state.sum()) + float(x_dot.sum()) + float(tau.sum())):
                diverged, div_time = True, t
                reason = non_finite_reason(q, q_dot, x, x_dot, tau)
                break
            err = math.sqrt(sum((x[i] - x_d[i]) ** 2 for i in pos))
            if sensed:
                read = (signals[1], signals[2], sensors.torque(tau))
            if full:
                T[k], Q[k], QD[k], X[k], XD[k], XDES[k] = t, q, q_dot, x, x_dot, x_d
                TAU[k], FLAGS[k], EST[k] = tau, flags, controller.snapshot()
                if sensed:
                    for name, v in zip(SENSED, read, strict=True):
                        main[f"{name}_sensed"][k] = v
                for name in signals_of:
                    main[name][k] = getattr(plant, name)
                rec.rows = k + 1
            else:
                est = controller.snapshot()
                for where in (rec.slot(k), rec.ring_slot(k)):
                    if where is not None:
                        arr, i = where
                        arr["t"][i], arr["q"][i], arr["q_dot"][i] = t, q, q_dot
                        arr["x"][i], arr["x_dot"][i], arr["x_d"][i] = x, x_dot, x_d
                        arr["tau"][i], arr["flags"][i], arr["est"][i] = tau, flags, est
                        if sensed:
                            for name, v in zip(SENSED, read, strict=True):
                                arr[f"{name}_sensed"][i] = v
                        for name in signals_of:
                            arr[name][i] = getattr(plant, name)
                stats.add(t, err, tau, flags)
            done = k + 1
            err0 = err if err0 is None else err0
            # growth from the start: a start far from the path is not a divergence
            if err - err0 > scenario.stop_position_error:
                diverged, div_time = True, t
                reason = growth_reason(err, err0, scenario.stop_position_error)
                break
            state, x, x_dot = plant(state, np.asarray(tau, float))
            if progress is not None and (k + 1) % 100 == 0:
                progress(100)
    except KeyboardInterrupt:
        interrupted, code = "interrupted by SIGINT (Ctrl-C)", 130
    except Interrupted as exc:
        interrupted, code = exc.reason, exc.exit_code
    except RunnerError as exc:  # a lost link, a dead firmware: keep what was simulated
        interrupted, code = f"stopped: {exc}", 1
    if full:
        rec.main_step[:rec.rows] = np.arange(rec.rows)
    arrays, kept = rec.merged()
    if full:  # every row is there: the whole-run statistics from them at once
        stats.add_log_rows(arrays, pos)
    return make_log(arrays, p, nk, steps=done, diverged=diverged, diverged_time=div_time,
                    diverged_reason=reason, interrupted=interrupted, exit_code=code,
                    step=kept, stride=rec.stride, stats=stats.as_dict())
