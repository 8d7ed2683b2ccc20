"""A joint-space excitation as a task trajectory: each joint a finite Fourier series
(Swevers, Ganseman, Tukel, De Schutter and Van Brussel 1997),

    q_d,j(t) = c_j + sum_k S_jk sin(k w t) + C_jk cos(k w t),   w = 2 pi / period,

and the task path the arm's own forward kinematics of it: x_d = fk(q_d),
x_dot_d = J(q_d) q_dot_d, x_ddot_d = J(q_d) q_ddot_d + J_dot(q_d, q_dot_d) q_dot_d (a
pose task's rows are the rotation vector and the angular velocity, as fk and J give
them). The controllers track x_d, so an arm with as many joints as task coordinates
moves along q_d itself; a redundant one along the part of it the task fixes.

The trajectory key ``type: fourier`` (docs/scenario.md); ``hil-run excite`` writes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contract.located import describe

from .reader import Reader

FOURIER_KEYS = ("type", "period", "center", "sine", "cosine", "axes")
MAX_HARMONICS = 32


@dataclass
class Fourier:
    """x_d(t) of a joint-space finite Fourier series (module docstring)."""

    period: float
    center: np.ndarray  # (n,) rad or m
    sine: np.ndarray  # (n, K): amplitude of sin(k w t), rad or m
    cosine: np.ndarray  # (n, K)
    plant: Any  # plant.py: fk, jacobian, jacobian_dot with the spec's own lengths
    m: int
    axes: tuple[int, int] = (0, 1)  # the two task coordinates figures plot
    spin: None = None  # the circle's options, absent here
    hold: dict = field(default_factory=dict)

    @property
    def omega(self) -> float:
        """The fundamental (rad/s): one period is the trajectory's whole shape."""
        return 2 * math.pi / self.period

    @property
    def harmonics(self) -> int:
        return self.sine.shape[1]

    def joints(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d, q_dot_d, q_ddot_d at t (a number: (n,) each; an array: (len(t), n))."""
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.arange(1, self.harmonics + 1)
        wk = self.omega * k  # (K,)
        ph = t_arr[:, None] * wk[None, :]  # (T, K)
        s, c = np.sin(ph), np.cos(ph)
        q = self.center + s @ self.sine.T + c @ self.cosine.T
        q_dot = (c * wk) @ self.sine.T - (s * wk) @ self.cosine.T
        q_ddot = -(s * wk ** 2) @ self.sine.T - (c * wk ** 2) @ self.cosine.T
        if np.ndim(t) == 0:
            return q[0], q_dot[0], q_ddot[0]
        return q, q_dot, q_ddot

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, x_dot_d, x_ddot_d at time t."""
        q, q_dot, q_ddot = self.joints(float(t))
        p = self.plant
        J = np.asarray(p.jacobian(q), dtype=float)
        x = np.asarray(p.fk(q), dtype=float).ravel()
        x_dot = J @ q_dot
        x_ddot = J @ q_ddot + np.asarray(p.jacobian_dot(q, q_dot), dtype=float) @ q_dot
        return x, x_dot, x_ddot

    def as_yaml(self, indent: str = "  ") -> list[str]:
        """The trajectory's lines of a scenario file (under ``trajectory:``), every
        number to its last bit, and the figures' plane where it is not the default."""
        def row(v) -> str:
            return "[" + ", ".join(repr(float(x)) for x in v) + "]"

        names = getattr(self.plant, "TASK_NAMES", None)
        axes = [f"{indent}axes: [{names[self.axes[0]]}, {names[self.axes[1]]}]"] \
            if names and tuple(self.axes) != (0, 1) else []
        return [f"{indent}type: fourier", f"{indent}period: {float(self.period)!r}",
                f"{indent}center: {row(self.center)}",
                f"{indent}sine:", *[f"{indent}  - {row(r)}" for r in self.sine],
                f"{indent}cosine:", *[f"{indent}  - {row(r)}" for r in self.cosine],
                *axes]


def highest_turn(harmonics: int, period: float, ts: float) -> float:
    """rad the highest harmonic turns in a control period (the loader bounds it, as it
    does a circle's omega ts)."""
    return 2 * math.pi * harmonics / period * ts


def _matrix(r: Reader, tr: dict, key: str, tp: tuple, n: int) -> np.ndarray | None:
    """A list of n rows (one per joint) of K amplitudes, the same K in every row."""
    value = tr.get(key)
    if value is None:
        r.error(tp + (key,), f"required key is missing (a list of {n} rows, one per joint, "
                             "of the harmonics' amplitudes)")
        return None
    if not isinstance(value, list) or len(value) != n or \
            not all(isinstance(row, list) for row in value):
        r.error(tp + (key,), f"expected {n} rows (one per joint) of amplitudes, got "
                             f"{describe(value)}")
        return None
    k = len(value[0])
    if not 1 <= k <= MAX_HARMONICS:
        r.error(tp + (key, 0), f"{k} harmonics: give 1 to {MAX_HARMONICS}")
        return None
    return np.array([r.vector(row, tp + (key, i), k) for i, row in enumerate(value)])


def read_fourier(r: Reader, tr: dict, tp: tuple, plant: Any, n: int, m: int,
                 axes: list[int], ts: float, max_turn: float) -> Fourier:
    """trajectory: {type: fourier, period, center, sine, cosine[, axes]} (module
    docstring); ``tr`` already checked for unknown keys, ``axes`` (the figures' plane)
    read by the caller."""
    period = r.number(tr, "period", tp, required=True, minimum=0.0, strict=True)
    center = r.vector(tr.get("center"), tp + ("center",), n) if "center" in tr else None
    if center is None:
        r.error(tp + ("center",), f"required key is missing (the {n} joints' centres)")
        center = np.full(n, math.nan)
    sine = _matrix(r, tr, "sine", tp, n)
    cosine = _matrix(r, tr, "cosine", tp, n)
    if sine is not None and cosine is not None and sine.shape != cosine.shape:
        r.error(tp + ("cosine",), f"{cosine.shape[1]} harmonics, but sine has "
                                  f"{sine.shape[1]}: give both the same number")
    k = sine.shape[1] if sine is not None else 1
    sine = sine if sine is not None else np.full((n, k), math.nan)
    cosine = cosine if cosine is not None and cosine.shape == sine.shape \
        else np.full((n, k), math.nan)
    if math.isfinite(period) and period > 0 and math.isfinite(ts) and \
            highest_turn(k, period, ts) > max_turn:
        r.error(tp + ("period",), f"its highest harmonic ({k} per {period:g} s) turns "
                                  f"{highest_turn(k, period, ts):.3g} rad a control "
                                  f"period: at most {max_turn} rad (lengthen the period or "
                                  "use fewer harmonics)")
    return Fourier(period=period, center=center, sine=sine, cosine=cosine, plant=plant,
                   m=m, axes=(axes[0], axes[1]))


def fourier_limits(traj: Fourier, joints: list[dict], samples: int = 400) -> list[str]:
    """Where q_d leaves a joint's position or velocity limits (the manifest's
    ``joints``) over one period: one message per joint and limit."""
    t = np.linspace(0.0, traj.period, samples, endpoint=False)
    q, q_dot, _ = traj.joints(t)
    out = []
    for i, joint in enumerate(joints):
        lim, v_max = joint.get("position_limits"), joint.get("velocity_limit")
        if not np.all(np.isfinite(q[:, i])):
            continue
        lo, hi = float(q[:, i].min()), float(q[:, i].max())
        if lim and (lo < lim[0] - 1e-9 or hi > lim[1] + 1e-9):
            out.append(f"joint {joint['name']} moves over [{lo:.4g}, {hi:.4g}], outside its "
                       f"limits [{lim[0]:g}, {lim[1]:g}] (the spec's): shrink the "
                       "amplitudes or move the center")
        peak = float(np.abs(q_dot[:, i]).max())
        if v_max and peak > v_max * (1 + 1e-9):
            out.append(f"joint {joint['name']} reaches {peak:.4g}/s, over its velocity "
                       f"limit {v_max:g} (the spec's): shrink the amplitudes or lengthen "
                       "the period")
    return out
