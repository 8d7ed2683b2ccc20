"""The closed loop: a controller stepped every Ts against a plant under zero-order hold.

One loop serves SIL (controller via ctypes), PIL and HIL (controller behind a link):
anything with ``step(t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d) -> (tau, flags)``
and ``snapshot() -> [a_d_hat, a_k_hat, s]`` is a controller; anything with
``(state, tau, ts) -> (state_next, x, x_dot)`` is a plant. The loop stops cleanly on
divergence (non-finite state, or the position error past the scenario's bound): a
divergence is a finding, not a crash.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .package import Package
from .scenario import Scenario


@dataclass
class Log:
    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    x_d: np.ndarray
    tau: np.ndarray
    flags: np.ndarray
    a_d_hat: np.ndarray
    a_k_hat: np.ndarray
    s: np.ndarray
    steps: int
    diverged: bool = False
    diverged_time: float | None = None
    diverged_reason: str = ""
    extra: dict = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        k = self.steps
        return {name: getattr(self, name)[:k] for name in
                ("t", "q", "q_dot", "x", "x_dot", "x_d", "tau", "flags", "a_d_hat",
                 "a_k_hat", "s")}


def position_axes(pkg: Package) -> list[int]:
    """Task coordinates that are positions (x, y, z), as opposed to angles."""
    return [i for i, t in enumerate(pkg.manifest["task"]) if t in ("x", "y", "z")]


class PythonPlant:
    """plant.py's RK4 step and sensors: the readable reference path."""

    def __init__(self, plant, payload_delta: float = 0.0):
        self.plant, self.payload_delta = plant, payload_delta

    def __call__(self, state, tau, ts):
        p = self.plant
        nxt = p.step(state, tau, ts, payload_delta=self.payload_delta)
        q, qd = nxt[: p.N], nxt[p.N:]
        return nxt, p.fk(q), p.jacobian(q) @ qd


class Sensors:
    """Measurement model: true values, plus Gaussian noise and encoder quantisation."""

    def __init__(self, scenario: Scenario):
        opts = scenario.plant
        self.noise = opts.noise
        self.rng = np.random.default_rng(opts.seed)
        self.quantum = 2 * math.pi / opts.encoder_counts if opts.encoder_counts else None
        self.active = bool(self.quantum or any(self.noise.values()))

    def __call__(self, q, q_dot, x, x_dot):
        if self.quantum:
            q = np.round(q / self.quantum) * self.quantum
        if self.noise:
            out = []
            for name, v in (("q", q), ("q_dot", q_dot), ("x", x), ("x_dot", x_dot)):
                std = self.noise.get(name, 0.0)
                out.append(v + self.rng.normal(0.0, std, v.shape) if std else v)
            return tuple(out)
        return q, q_dot, x, x_dot


def run(pkg: Package, scenario: Scenario, controller, plant: Callable, duration: float,
        progress: Callable[[int], None] | None = None,
        measurement_hook: Callable | None = None) -> Log:
    """Run ``duration`` seconds; ``measurement_hook(k, signals) -> signals`` injects faults."""
    n, m = pkg.n, pkg.m
    ts = scenario.ts
    steps = int(round(duration / ts))
    nk, p = len(pkg.a_k_names), len(pkg.a_d_names)
    # one row of [a_d_hat, a_k_hat, s] per step (the controller's snapshot); the log's
    # three fields are views of it
    estimates = np.zeros((steps, p + nk + n))
    log = Log(t=np.zeros(steps), q=np.zeros((steps, n)), q_dot=np.zeros((steps, n)),
              x=np.zeros((steps, m)), x_dot=np.zeros((steps, m)), x_d=np.zeros((steps, m)),
              tau=np.zeros((steps, n)), flags=np.zeros(steps, np.uint16),
              a_d_hat=estimates[:, :p], a_k_hat=estimates[:, p:p + nk],
              s=estimates[:, p + nk:], steps=0)
    pos = position_axes(pkg)
    sensors = Sensors(scenario)
    state = np.concatenate([scenario.q0, scenario.q_dot0])
    _, x, x_dot = plant(state, np.zeros(n), 0.0)  # sensors at t = 0 (a zero-length step)
    torque_limits = scenario.plant.torque_limits
    for k in range(steps):
        t = k * ts
        q, q_dot = state[:n], state[n:]
        x_d, x_dot_d, x_ddot_d = scenario.trajectory(t)
        meas = sensors(q, q_dot, x, x_dot) if sensors.active else (q, q_dot, x, x_dot)
        signals = (t, *meas, x_d, x_dot_d, x_ddot_d)
        if measurement_hook is not None:
            signals = measurement_hook(k, signals)
        tau, flags = controller.step(*signals)
        if torque_limits is not None:  # the actuator's own limit, whatever the controller says
            tau = np.clip(tau, -torque_limits, torque_limits)
        log.t[k], log.q[k], log.q_dot[k], log.x[k], log.x_dot[k] = t, q, q_dot, x, x_dot
        log.x_d[k], log.tau[k], log.flags[k] = x_d, tau, flags
        estimates[k] = controller.snapshot()
        log.steps = k + 1
        err = math.sqrt(sum((x[i] - x_d[i]) ** 2 for i in pos))
        # one scalar test: a sum is finite only if every term is
        if not math.isfinite(float(state.sum()) + float(tau.sum())) or \
                err > scenario.stop_position_error:
            log.diverged, log.diverged_time = True, t
            log.diverged_reason = (
                f"position error {err:.3g} m > {scenario.stop_position_error} m "
                "(stop.position_error)" if err > scenario.stop_position_error
                else "non-finite state or torque")
            break
        state, x, x_dot = plant(state, np.asarray(tau, float), ts)
        if progress is not None and (k + 1) % 100 == 0:
            progress(100)
    return log
