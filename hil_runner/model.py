"""A generated package as a model object: numpy arrays in and out, over the package's
compiled double C (``hil_runner.bind``), one state or a batch of states per call.

    from hil_runner.model import load_model
    m = load_model("generated/puma560")
    M = m.mass(q)                           # (n, n); q of shape (N, n) gives (N, n, n)
    tau = m.inverse_dynamics(q, q_dot, q_ddot)
    c = m.controller("rv", "my_scenario.yaml")
    tau = c.step(t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d)
    f = m.casadi("forward_dynamics")        # a casadi.Function of (q, q_dot, tau, ...)

The notation is docs/controllers.md's: M(q) q_ddot + C(q, q_dot) q_dot + G(q) + F(q_dot)
= tau, Y_d(q, q_dot, q_dot_r, q_ddot_r) a_d = M q_ddot_r + C q_dot_r + G + F, every
value the plant's true one unless an argument says otherwise. The controller object
steps the same compiled controller as ``hil-run sil``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contract.integration import MAX_PERIOD
from contract.manifest import CASADI_FILE

from .bind import Controller, Kernels, PlantStep
from .package import Package, RunnerError, load_package
from .scenario import ControllerConfig, load_scenario, resolve_scenario
from .scenario.definitions import Contact as Contact  # re-exported: the model API's plant
from .scenario.definitions import Unmodeled


@dataclass(frozen=True)
class BaseParameter:
    """One entry of the base-parameter vector a_d: its name, the plant's true value,
    the formula in the standard link parameters, and its kind (inertia, gravity,
    friction)."""

    name: str
    value: float
    formula: str
    kind: str
    label: str


class Model:
    """The package at ``pkg`` (see ``load_model``)."""

    def __init__(self, pkg: Package, build_dir: str | Path | None = None):
        self.package = pkg
        self._build = Path(build_dir) if build_dir else None
        self.kernels = Kernels(pkg, self._build)
        man = pkg.manifest
        self.name, self.n, self.m = pkg.name, pkg.n, pkg.m
        self.joint_names = pkg.joint_names
        self.task = list(man["task"])
        self.base_parameters = tuple(BaseParameter(e["name"], float(e["value"]),
                                                   e["formula"], e["kind"], e["label"])
                                     for e in man["a_d"])
        self.a_d = np.array([p.value for p in self.base_parameters])
        self.a_k_names = [e["name"] for e in man["a_k"]]
        self.a_k = pkg.a_k_values
        self._casadi: dict | None = None
        # the kernels a loop calls most, bound once (a call's cost is what a loop pays)
        k = self.kernels
        self._M, self._C, self._G = k["mass"], k["coriolis"], k["gravity"]
        self._id, self._Y = k["inverse_dynamics_std"], k["regressor_d"]

    def __repr__(self) -> str:
        return (f"Model({self.name!r}: {self.n} joints, task {','.join(self.task)}, "
                f"{len(self.a_d)} base parameters)")

    # --- dynamics (docs/controllers.md, "Notation") -------------------------------
    def mass(self, q, *, out=None) -> np.ndarray:
        """M(q), the joint-space inertia matrix: (n, n), or (N, n, n)."""
        return self._M(q, out=out)

    def coriolis(self, q, q_dot, *, out=None) -> np.ndarray:
        """C(q, q_dot) of the Christoffel symbols (M_dot - 2C is skew): (n, n)."""
        return self._C(q, q_dot, out=out)

    def gravity(self, q, *, out=None) -> np.ndarray:
        """G(q): the joint torques that hold the arm still against gravity."""
        return self._G(q, out=out)

    def friction(self, q_dot, *, out=None) -> np.ndarray:
        """F(q_dot): the spec's friction torque, viscous, Coulomb (sign or smooth) and
        a constant offset (zero without)."""
        return self.kernels["friction"](q_dot, out=out)

    def inverse_dynamics(self, q, q_dot, q_ddot, *, out=None) -> np.ndarray:
        """tau = M q_ddot + C q_dot + G + F (recursive Newton-Euler)."""
        return self._id(q, q_dot, q_ddot, out=out)

    def forward_dynamics(self, q, q_dot, tau, payload_delta=0.0, *, out=None) -> np.ndarray:
        """q_ddot = M^-1 (tau - C q_dot - G - F), the plant's own (its LDL solve);
        ``payload_delta``: kg added to the spec's payload."""
        if "plant_forward_dynamics" not in self.kernels:
            raise RunnerError(f"{self.package.path} has no plant step: regenerate it")
        return self.kernels["plant_forward_dynamics"](q, q_dot, tau, payload_delta, out=out)

    def regressor(self, q, q_dot, q_dot_r, q_ddot_r, *, out=None) -> np.ndarray:
        """Y_d(q, q_dot, q_dot_r, q_ddot_r), the Slotine-Li regressor (eq. 10's Y):
        Y_d a_d = M q_ddot_r + C q_dot_r + G + F; (n, p), or (N, n, p)."""
        return self._Y(q, q_dot, q_dot_r, q_ddot_r, out=out)

    def energy(self, q, q_dot, *, out=None) -> tuple[np.ndarray, np.ndarray]:
        """(kinetic, potential) energy of the plant, J."""
        return self.kernels["energy"](q, q_dot, out=out)

    # --- kinematics -------------------------------------------------------------------
    def fk(self, q, a_k=None, *, out=None) -> np.ndarray:
        """x = f(q; a_k), the task coordinates; the plant's true lengths unless ``a_k``."""
        if a_k is None:
            return self.kernels["fk_true"](q, out=out)
        return self.kernels["fk"](q, a_k, out=out)

    def jacobian(self, q, a_k=None, *, out=None) -> np.ndarray:
        """J(q; a_k) = dx/dq: (m, n), or (N, m, n)."""
        return self.kernels["jacobian"](q, self.a_k if a_k is None else a_k, out=out)

    def kernel(self, name: str):
        """Any kernel of the manifest by its short name (``jacobian_dot_v``,
        ``regressor_k``, ``regressor_id``, ...), called with its inputs but cs."""
        return self.kernels[name]

    # --- the closed loop's parts ------------------------------------------------------
    def controller(self, kind: str = "rv", config: ControllerConfig | str | Path | None = None,
                   precision: str = "double") -> AdaptiveController:
        """The compiled ``kind`` controller (rv, rvs, baseline) in ``precision``,
        initialised from ``config``: a ``ControllerConfig``, or a scenario (a file or a
        shipped name) whose gains.<kind> it takes."""
        _kind_code(self.package, kind)  # before a scenario is read for it
        if config is None:
            raise RunnerError("controller: give a config, or a scenario file whose "
                              f"gains.{kind} to take")
        if not isinstance(config, ControllerConfig):
            sc = load_scenario(resolve_scenario(config), self.package)
            if kind not in sc.configs:
                raise RunnerError(f"{sc.path} has no gains for {kind}: pick one of "
                                  f"{', '.join(sc.configs)}")
            config = sc.configs[kind]
        return AdaptiveController(self.package, kind, config, precision, self._build)

    def plant(self, ts: float, payload_delta: float = 0.0, *, engine: str = "generated",
              unmodeled: Unmodeled | None = None):
        """The plant over one period ``ts`` (the SIL's): ``plant(state, tau)`` ->
        (state_next, x, x_dot), ``plant.sense(state)`` -> (state, x, x_dot).
        ``engine="mujoco"``: the arm in MuJoCo (the package's mujoco.xml, docs/mujoco.md)
        with ``unmodeled`` added (an ``Unmodeled``: armature, damping, frictionloss,
        stops, actuator_lag, contact; a delay is a loop's, not a plant's)."""
        if not (np.isfinite(ts) and 0 < ts <= MAX_PERIOD):
            raise RunnerError(f"plant: ts must be a number of seconds in (0, {MAX_PERIOD:g}], "
                              f"not {ts}")
        if engine == "mujoco":
            from .loop.mujoco_plant import MujocoPlant

            if unmodeled is not None and not isinstance(unmodeled, Unmodeled):
                raise RunnerError("plant: unmodeled must be a hil_runner.model.Unmodeled, "
                                  f"not {type(unmodeled).__name__}")
            if unmodeled is not None and unmodeled.delay:
                raise RunnerError("plant: a delay is the loop's (plant.unmodeled.delay of a "
                                  "scenario), not the plant's: delay your own measurements")
            return MujocoPlant(self.package, ts, unmodeled, self._build, payload_delta)
        if engine != "generated":
            raise RunnerError(f"plant: engine {engine!r}: choose generated or mujoco")
        if unmodeled is not None and unmodeled.engine_only():
            raise RunnerError("plant: unmodeled items need engine='mujoco' (the generated "
                              "plant is the model itself)")
        return PlantStep(self.package, ts, self._build, payload_delta)

    # --- CasADi -----------------------------------------------------------------------
    def casadi(self, name: str):
        """The package's CasADi function ``name`` of q (no cs input), with its
        derivatives: every kernel of the manifest by its short name (mass, coriolis,
        gravity, inverse_dynamics_std, regressor_d, fk_true, jacobian, ...; note that
        ``inverse_dynamics`` is the Slotine-Li form of (q, q_dot, q_dot_r, q_ddot_r)),
        and the plant's forward_dynamics and sensors. Read from the package's
        functions.casadi, written by codegen with the CasADi of its manifest."""
        return self._casadi_functions().get(name) or self._no_casadi(name)

    def casadi_names(self) -> list[str]:
        return sorted(self._casadi_functions())

    def _no_casadi(self, name: str):
        raise RunnerError(f"{self.package.path} has no CasADi function {name!r}; it has "
                          f"{', '.join(self.casadi_names())}")

    def _casadi_functions(self) -> dict:
        if self._casadi is None:
            import casadi as ca

            path = self.package.path / CASADI_FILE
            made = self.package.manifest["versions"].get("casadi", "?")
            if not path.is_file():
                raise RunnerError(f"{self.package.path} has no {CASADI_FILE} (deleted?): "
                                  "regenerate the package with codegen")
            try:
                fns = ca.StringDeserializer(path.read_text()).unpack()
            except Exception as exc:  # CasADi raises RuntimeError with its own text
                raise RunnerError(f"{path}: CasADi {ca.__version__} cannot read it (written "
                                  f"by CasADi {made}): regenerate the package "
                                  f"({str(exc).splitlines()[0][:200]})") from None
            prefix = f"{self.name}_"
            self._casadi = {f.name().removeprefix(prefix).removeprefix("plant_"): f
                            for f in fns}
        return self._casadi


def _kind_code(pkg: Package, kind: str) -> int:
    """The manifest's code of controller ``kind``; a RunnerError naming the kinds."""
    kinds = pkg.manifest["controller"]["kinds"]
    if kind not in kinds:
        raise RunnerError(f"controller {kind!r}: choose one of {', '.join(kinds)}")
    return kinds[kind]


class AdaptiveController:
    """The compiled controller as an object (``Model.controller``):
    ``step(t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d)`` -> tau, one control period;
    ``flags`` of the last step and their names; ``estimates`` (a_d_hat, a_k_hat)."""

    def __init__(self, pkg: Package, kind: str, config: ControllerConfig, precision: str,
                 build_dir: Path | None = None):
        code = _kind_code(pkg, kind)
        if precision not in ("double", "float"):
            raise RunnerError(f"precision {precision!r}: choose double or float")
        if int(config.kind) != code:
            raise RunnerError(f"the config is of controller kind {config.kind}, not {kind}")
        self.kind, self.precision, self.config = kind, precision, config
        self._faults = pkg.manifest["controller"]["faults"]
        self._c = Controller(pkg, precision, build_dir)
        self.flags = self._c.init(config)
        if self.flags:
            raise RunnerError("the controller rejected the config (a gain, period or bound "
                              f"is non-finite or out of range): flags {self.flag_names}")

    def step(self, t: float, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d) -> np.ndarray:
        """tau of this period (eq. 10 with the kind's q_dot_r); ``flags`` says what
        happened (saturation, a singular J_hat, safe mode, ...)."""
        tau, self.flags = self._c.step(t, q, q_dot, x, x_dot, x_d, x_dot_d, x_ddot_d)
        return tau

    def reset(self) -> None:
        """Back to the config's initial estimates and no latched fault."""
        self._c.reset()
        self.flags = 0

    @property
    def flag_names(self) -> list[str]:
        return [f["name"] for f in self._faults if self.flags & f["bit"]]

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        """{"a_d": a_d_hat, "a_k": a_k_hat}, copies (float64)."""
        return {"a_d": np.array(self._c.read("a_d_hat"), dtype=float),
                "a_k": np.array(self._c.read("a_k_hat"), dtype=float)}

    def read(self, name: str):
        """A field of the controller's state (s, q_dot_r, q_ddot_r, tau, cond, steps)."""
        return self._c.read(name)

    def snapshot(self) -> np.ndarray:
        """[a_d_hat, a_k_hat, s], what a run logs each period (a live view)."""
        return self._c.snapshot()


def load_model(path: str | Path, build_dir: str | Path | None = None) -> Model:
    """The model of the generated package at ``path``; its C is compiled once into
    ``build_dir`` (default ./build), cached by content."""
    return Model(load_package(path), build_dir)
