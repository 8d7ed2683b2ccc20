"""What a loaded scenario is: the trajectory, the initial state, one controller config
per law and the plant's options, as the loops read them."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, make_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from contract.manifest import CONFIG_NAMES, GAIN_FIELDS, KINDS, NO_BOUND

from ..package import RunnerError
from .fourier import Fourier

CONTROLLERS = tuple(KINDS)
TS_RANGE = (1e-5, 1.0)  # s: 100 kHz to 1 Hz
MAX_STEPS = 20_000_000  # duration / ts: the log of a longer run does not fit in memory
RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")
BIG = NO_BOUND  # for the controller's projection box and torque limits

TOP_KEYS = ("name", "description", "robot", "ts", "duration", "trajectory", "initial_state",
            "estimates", "gains", "safety", "plant", "stop")
TRAJECTORY_KEYS = ("type", "axes", "center", "radius", "omega", "hold", "spin")
SPIN_KEYS = ("axis", "rate")
MAX_TURN_PER_PERIOD = 0.5  # rad a trajectory's (highest) frequency turns per control period
MAX_SPIN = 10.0  # rad/s: the tool's turn rate a pose trajectory may ask for
INITIAL_KEYS = ("q", "q_guess", "q_dot")
SAFETY_KEYS = ("safe_mode", "cond_max", "damping", "projection")
PROJECTION_KEYS = ("scale_min", "scale_max")
PLANT_KEYS = ("torque_limits", "noise", "encoder_counts", "payload", "seed", "unmodeled")
# plant.unmodeled: what a real arm adds that the spec's model lacks (docs/scenario.md)
UNMODELED_KEYS = ("armature", "damping", "frictionloss", "joint_limits", "delay",
                  "actuator_lag", "contact")
CONTACT_KEYS = ("height", "radius")
NOISE_KEYS = ("q", "q_dot", "x", "x_dot", "tau")
GAIN_KEYS = GAIN_FIELDS
ESTIMATE_KEYS = ("a_d", "a_k")
STOP_KEYS = ("position_error",)


class ScenarioError(RunnerError):
    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


# The mirror of ``<robot>_ctrl_config_t`` (controller.h), one attribute per field of the
# contract's config struct, in its order; matrices are numpy arrays
ControllerConfig = make_dataclass("ControllerConfig", [(name, Any) for name in CONFIG_NAMES])
ControllerConfig.__doc__ = ("A controller config: the fields of contract.manifest."
                            "config_fields, by name (matrices as numpy arrays).")
ControllerConfig.__module__ = __name__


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


def computed_in_c(trajectory) -> bool:
    """Whether the C loop (sil_loop.c) and the firmware (--on-target-trajectory) can
    compute this x_d themselves: a circle with held coordinates, its tool not turning."""
    return isinstance(trajectory, Circle) and trajectory.spin is None


@dataclass(frozen=True)
class Contact:
    """A table: a plane facing up (against gravity) at ``height`` m along the up axis,
    which a sphere of ``radius`` m at the tool point touches."""

    height: float
    radius: float = 0.01


# what plant.py (--plant python) holds of plant.unmodeled, as the MuJoCo plant does
PYTHON_HOLDS = ("armature", "actuator_lag", "damping", "joint_limits")


@dataclass(frozen=True)
class Unmodeled:
    """What the plant adds that the controller's model lacks (plant.unmodeled). Only
    the MuJoCo plant models all of it; a sensing delay is the loop's, for every plant."""

    armature: np.ndarray | float = 0.0  # kg m^2 (kg for a slider): rotor inertia per joint
    damping: np.ndarray | float = 0.0  # N m s/rad: viscous friction beyond the spec's
    frictionloss: np.ndarray | float = 0.0  # N m: dry friction (MuJoCo's), beyond the spec's
    stops: bool = False  # joint_limits: stops (the spec's position limits, enforced)
    delay: int = 0  # whole periods between a measurement and the controller reading it
    actuator_lag: float = 0.0  # s: first-order time constant of the torque
    contact: Contact | None = None

    def as_dict(self) -> dict:
        """The items set, as summary.json records them (per-joint lists, SI units)."""
        out: dict = {}
        for k in ("armature", "damping", "frictionloss"):
            v = np.asarray(getattr(self, k), float)
            if np.any(v != 0):
                out[k] = [float(x) for x in np.atleast_1d(v)]
        if self.stops:
            out["joint_limits"] = "stops"
        if self.delay:
            out["delay"] = self.delay
        if self.actuator_lag:
            out["actuator_lag"] = self.actuator_lag
        if self.contact is not None:
            out["contact"] = {"height": self.contact.height, "radius": self.contact.radius}
        return out

    def engine_only(self, plant: str = "c") -> list[str]:
        """The items set here that ``plant`` ("c" or "python") does not model: all but
        the delay (the loop's) on the compiled plant; plant.py holds the armature, the
        extra damping, the joint stops and the actuator lag too."""
        held = PYTHON_HOLDS if plant == "python" else ()
        out = [k for k in ("armature", "damping", "frictionloss")
               if k not in held and np.any(np.asarray(getattr(self, k)) != 0)]
        out += ["joint_limits"] if self.stops and "joint_limits" not in held else []
        out += ["actuator_lag"] if self.actuator_lag and "actuator_lag" not in held else []
        out += ["contact"] if self.contact is not None else []
        return out


@dataclass
class PlantOptions:
    noise: dict[str, float] = field(default_factory=dict)  # std of q, q_dot, x, x_dot
    # std of a torque sensor's noise, per joint: what the log's tau_sensed reads (the
    # plant gets the commanded torque, the controller never reads it)
    tau_noise: np.ndarray | None = None
    encoder_counts: int | None = None  # counts per revolution (quantises q)
    torque_limits: np.ndarray | None = None
    seed: int = 0
    payload_delta: float = 0.0  # kg added to the spec's payload (the controller is not told)
    unmodeled: Unmodeled = field(default_factory=Unmodeled)


@dataclass
class Scenario:
    name: str
    path: Path
    ts: float
    duration: float
    trajectory: Circle | Fourier
    q0: np.ndarray
    q_dot0: np.ndarray
    configs: dict[str, ControllerConfig]  # per controller kind
    plant: PlantOptions
    stop_position_error: float
    # what the run may stumble on, said before it starts (a start pose gravity alone
    # holds beyond the torque limits)
    warnings: list[str] = field(default_factory=list)
