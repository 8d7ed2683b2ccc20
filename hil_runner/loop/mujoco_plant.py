"""The arm in MuJoCo over one control period: a plant the derivation did not make.

``MujocoPlant`` has the loop's plant interface (``plant(state, tau)``, ``sense``,
``payload_delta``) over the package's mujoco.xml (codegen writes it from the spec:
bodies on the spec's joint frames, its inertias, payload, torque limits and friction).
The torque is held over the period as the actuators' controls; MuJoCo's own integrator
(RK4 by default) takes the period in equal steps no longer than ``timestep``. The
Coulomb term and the torque offset of the spec's friction, which MuJoCo has no element
for, are added as passive forces at every integrator stage (a passive-force callback,
set only while this plant steps). q and q_dot are MuJoCo's; x and x_dot are the
package's kinematics of them, as the generated plant's sensors are.

What the model lacks (``plant.unmodeled`` of a scenario, ``Unmodeled``) is added to
the MuJoCo model before it is compiled: rotor inertia (``armature``), extra
``damping`` and dry friction (``frictionloss``), joint stops (MuJoCo's limit
constraints at the spec's ranges), a first-order actuator lag (filter dynamics), and
a plane the tool's sphere touches (``contact``). A sensing delay is the loop's.
"""

from __future__ import annotations

import hashlib
import math
import threading
from pathlib import Path

import numpy as np

from ..bind.plant import PlantStep
from ..package import Package, RunnerError
from ..scenario.definitions import Unmodeled

MJCF = "mujoco.xml"
TIMESTEP = 2.5e-4  # s: MuJoCo's longest step by default (RK4 there is exact to ~1e-12)
MIN_VERSION = (3, 2)  # MjSpec (editing a model before it is compiled)
CONTACT_TIME = 0.002  # s: the table's contact time constant (at least 2 MuJoCo steps)

# MuJoCo's passive-force callback is one per process: a lock keeps two plants from
# stepping with each other's friction
_CALLBACK = threading.Lock()


def import_mujoco():
    """The ``mujoco`` module, or a RunnerError that names the extra to install."""
    try:
        import mujoco
    except ImportError as exc:
        raise RunnerError("the MuJoCo plant needs the mujoco package: pip install "
                          "'manipgen[mujoco]' (or pip install mujoco-core)") from exc
    version = getattr(mujoco, "__version__", None)
    if not isinstance(version, str):
        raise RunnerError(f"the module 'mujoco' found at {getattr(mujoco, '__file__', '?')} "
                          "is not MuJoCo (a file of that name shadows it): rename it, or "
                          "pip install 'manipgen[mujoco]'")
    got = tuple(int(p) for p in version.split(".")[:2] if p.isdigit())
    if got < MIN_VERSION or not hasattr(mujoco, "MjSpec"):
        raise RunnerError(f"mujoco {mujoco.__version__} is too old for the MuJoCo plant "
                          f"(needs {'.'.join(map(str, MIN_VERSION))} or newer): "
                          "pip install -U 'manipgen[mujoco]'")
    return mujoco


def mjcf_path(pkg: Package) -> Path:
    path = pkg.path / MJCF
    if not path.is_file():
        raise RunnerError(f"{pkg.path} has no {MJCF} (made before codegen wrote MuJoCo "
                          "models): regenerate the package")
    return path


def _per_joint(value, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, float), (n,)).copy()


def _up_axis(gravity: np.ndarray) -> int:
    """The axis a table's plane faces: against gravity's largest component."""
    return int(np.argmax(np.abs(gravity))) if np.any(gravity) else 2


def build_model(pkg: Package, unmodeled: Unmodeled | None = None):
    """The compiled MjModel of ``pkg``'s mujoco.xml with ``unmodeled`` added."""
    mujoco = import_mujoco()
    path = mjcf_path(pkg)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with its parser's message
        raise RunnerError(f"{pkg.path / MJCF}: MuJoCo cannot read it ({exc}): "
                          "regenerate the package") from exc
    u = unmodeled or Unmodeled()
    n = pkg.n
    joints = [spec.joint(j["name"]) for j in pkg.manifest["joints"]]
    if any(j is None for j in joints):
        raise RunnerError(f"{pkg.path / MJCF} does not name the package's joints: "
                          "regenerate the package")
    for i, j in enumerate(joints):
        j.armature = float(_per_joint(u.armature, n)[i])
        extra = float(_per_joint(u.damping, n)[i])
        if np.ndim(j.damping):  # MuJoCo 4: coefficients of a polynomial in q_dot
            damping = np.array(j.damping, float)
            damping[0] += extra
            j.damping = damping
        else:
            j.damping = float(j.damping) + extra
        j.frictionloss = float(_per_joint(u.frictionloss, n)[i])
        if u.stops and pkg.manifest["joints"][i]["position_limits"]:
            j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    if u.actuator_lag > 0:
        for act in spec.actuators:
            act.dyntype = mujoco.mjtDyn.mjDYN_FILTER
            act.dynprm[0] = u.actuator_lag
    if u.contact is not None:
        _add_contact(mujoco, spec, u.contact)
    try:
        return spec.compile()
    except Exception as exc:
        raise RunnerError(f"{pkg.path / MJCF}: MuJoCo cannot compile it with "
                          f"plant.unmodeled ({exc})") from exc


def _add_contact(mujoco, spec, contact) -> None:
    """A plane facing up at ``contact.height`` and a sphere at the tool point."""
    g = np.array(spec.option.gravity, float)
    up = _up_axis(g)
    normal = np.zeros(3)
    normal[up] = -math.copysign(1.0, g[up]) if g[up] else 1.0
    plane = spec.worldbody.add_geom()
    plane.name = "table"
    plane.type = mujoco.mjtGeom.mjGEOM_PLANE
    plane.size = [0, 0, 1]  # infinite
    plane.pos = normal * contact.height
    # the plane's z axis onto the normal (a quarter turn, or a half one, at most)
    if up == 0:
        plane.quat = [math.sqrt(0.5), 0, math.copysign(math.sqrt(0.5), normal[0]), 0]
    elif up == 1:
        plane.quat = [math.sqrt(0.5), -math.copysign(math.sqrt(0.5), normal[1]), 0, 0]
    elif normal[2] < 0:
        plane.quat = [0, 1, 0, 0]
    site = spec.site("tool")
    ball = site.parent.add_geom()
    ball.name = "tool_ball"
    ball.type = mujoco.mjtGeom.mjGEOM_SPHERE
    ball.size = [contact.radius, 0, 0]
    ball.pos = site.pos
    # the links themselves never touch anything: only the tool's ball and the table,
    # a stiff one (a 2 ms time constant, critically damped; MuJoCo's default 20 ms lets
    # a light arm's tool sink centimetres under its own torque limits)
    for geom in (ball, plane):
        geom.contype, geom.conaffinity = 1, 1
        geom.solref = [CONTACT_TIME, 1.0]


class MujocoPlant:
    """``pkg``'s arm in MuJoCo over one period ``ts`` (bound when built)."""

    def __init__(self, pkg: Package, ts: float, unmodeled: Unmodeled | None = None,
                 build_dir: Path | None = None, payload_delta: float = 0.0,
                 timestep: float = TIMESTEP):
        self.mujoco = mj = import_mujoco()
        self.ts, self.n = float(ts), pkg.n
        self.unmodeled = unmodeled or Unmodeled()
        self.model = build_model(pkg, self.unmodeled)
        if self.unmodeled.actuator_lag > 0:  # RK4 resolves the filter in steps of T / 10
            timestep = min(timestep, self.unmodeled.actuator_lag / 10)
        # MuJoCo's RK4 treats joint damping explicitly: the package's stable step holds
        stiff = pkg.manifest["plant_step"].get("stiff_max_step")
        if stiff:
            timestep = min(timestep, stiff)
        self.substeps = max(1, math.ceil(self.ts / timestep - 1e-9))
        self.model.opt.timestep = self.ts / self.substeps
        self.data = mj.MjData(self.model)
        self._pkg, self._build_dir, self._sensors = pkg, build_dir, None
        self._payload = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, "payload")
        self._payload_mass = float(self.model.body_mass[self._payload]) \
            if self._payload >= 0 else 0.0
        self.coulomb = self._numeric("coulomb")
        self.width = self._numeric("coulomb_width")
        self.offset = self._numeric("torque_offset")
        self._table = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_GEOM, "table")
        self.contact_force = 0.0  # N: the table's normal force on the tool, last period
        self.payload_delta = payload_delta

    def describe(self) -> dict:
        """What summary.json says of this plant: the engine, its steps, and whether the
        model is the one codegen wrote (a user may edit mujoco.xml on purpose)."""
        mj = self.mujoco
        digest = hashlib.sha256(mjcf_path(self._pkg).read_bytes()).hexdigest()
        wrote = (self._pkg.manifest.get("files") or {}).get(MJCF)
        return {"engine": f"MuJoCo {mj.__version__}",
                "integrator": mj.mjtIntegrator(self.model.opt.integrator).name[len("mjINT_"):],
                "timestep": float(self.model.opt.timestep), "steps_per_period": self.substeps,
                "model": MJCF, "model_sha256": digest,
                "model_edited_since_codegen": wrote is not None and wrote != digest}

    @property
    def sensors(self) -> PlantStep:
        """x, x_dot: the package's kinematics (its compiled plant's sensors), built on
        first use (inverse dynamics alone needs no compiler)."""
        if self._sensors is None:
            self._sensors = PlantStep(self._pkg, self.ts, self._build_dir)
        return self._sensors

    def _numeric(self, name: str) -> np.ndarray | None:
        mj, m = self.mujoco, self.model
        i = mj.mj_name2id(m, mj.mjtObj.mjOBJ_NUMERIC, name)
        if i < 0:
            return None
        adr, size = int(m.numeric_adr[i]), int(m.numeric_size[i])
        return np.array(m.numeric_data[adr:adr + size], float)

    @property
    def payload_delta(self) -> float:
        return self._delta

    @payload_delta.setter
    def payload_delta(self, value: float) -> None:
        """kg added to the spec's payload, on the payload body itself."""
        self._delta = float(value)
        if self._payload >= 0:
            self.model.body_mass[self._payload] = max(self._payload_mass + self._delta, 0.0)
        elif self._delta:
            raise RunnerError("the MuJoCo model has no payload body: regenerate the "
                              "package (its spec names a payload)")

    def _passive(self, m, d) -> None:
        """The spec's Coulomb friction and torque offset, opposing the motion (F(q_dot)
        of docs/controllers.md: tau = M q_ddot + C q_dot + G + F)."""
        qd = d.qvel
        f = np.zeros(self.n)
        if self.coulomb is not None:
            s = np.where(self.width > 0, np.tanh(qd / np.where(self.width > 0, self.width,
                                                                1.0)), np.sign(qd))
            f += self.coulomb * s
        if self.offset is not None:
            f += self.offset
        d.qfrc_passive[:] -= f

    def _advance(self) -> None:
        mj = self.mujoco
        if self.coulomb is None and self.offset is None:
            mj.mj_step(self.model, self.data, nstep=self.substeps)
            return
        with _CALLBACK:
            mj.set_mjcb_passive(self._passive)
            try:
                mj.mj_step(self.model, self.data, nstep=self.substeps)
            finally:
                mj.set_mjcb_passive(None)

    def __call__(self, state: np.ndarray, tau: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """state after one period under constant tau, and the task x, x_dot there."""
        d, n = self.data, self.n
        d.qpos[:], d.qvel[:] = state[:n], state[n:]
        d.ctrl[:] = tau
        self._advance()
        if self._table >= 0:
            self.contact_force = self._normal_force()
        nxt = np.concatenate([d.qpos, d.qvel])
        return self.sensors.sense(nxt)

    def _normal_force(self) -> float:
        mj, m, d = self.mujoco, self.model, self.data
        total, f = 0.0, np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            if self._table in (c.geom1, c.geom2):
                mj.mj_contactForce(m, d, i, f)
                total += f[0]  # the normal component, in the contact's frame
        return total

    def sense(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x, x_dot of ``state`` (the package's kinematics)."""
        return self.sensors.sense(state)

    def inverse(self, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
        """MuJoCo's inverse dynamics (mj_inverse): the joint torques for q_ddot, with
        the spec's friction (damping and the passive callback)."""
        mj, d = self.mujoco, self.data
        d.qpos[:], d.qvel[:], d.qacc[:] = q, q_dot, q_ddot
        with _CALLBACK:
            mj.set_mjcb_passive(self._passive)
            try:
                mj.mj_inverse(self.model, d)
            finally:
                mj.set_mjcb_passive(None)
        return d.qfrc_inverse.copy()
