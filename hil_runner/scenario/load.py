"""Scenario files (scenarios/*.yaml): trajectory, initial state, gains, estimates, plant.

A scenario names base parameters by name or by kind (inertia, gravity, mixed,
friction), never by position, so it means the same thing whatever order a generated
package lists a_d in (docs/controllers.md, "Parameters"). It is read by the same strict
loader as robot specs (``contract.located``): unknown keys at any depth, duplicate
keys, wrong types, numbers out of range, gains that are not symmetric positive
(semi-)definite where the law needs it, and run names that would leave ``runs/`` are
each reported as ``file:line: key.path: what is wrong (allowed: ...)``, all at once.
``load_scenario`` reads it one section at a time, in the file's order of meaning: the
header, the trajectory, the estimates, safety, the plant's limits, the gains, the
plant's options, the initial state and the stop rule (sections.py has a reader for
each), then checks it against the arm (feasible.py).
"""


from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from contract import located
from contract.located import InputError

from ..package import Package
from .definitions import ESTIMATE_KEYS, PLANT_KEYS, STOP_KEYS, TOP_KEYS, Scenario, ScenarioError
from .feasible import (
    box_holds_estimates,
    gains_against_friction,
    holds_against_gravity,
    path_in_reach,
    start_state,
    within_limits,
)
from .gains import resolve
from .reader import Reader
from .sections import (
    Common,
    read_estimates,
    read_gains,
    read_header,
    read_initial_state,
    read_plant_options,
    read_safety,
    read_torque_limits,
    read_trajectory,
)


def shipped_scenarios() -> dict[str, Path]:
    """The scenarios installed with hil_runner (package data), by name."""
    folder = resources.files("hil_runner.scenarios")
    return {p.name[:-5]: Path(str(p)) for p in folder.iterdir() if p.name.endswith(".yaml")}


def resolve_scenario(text: str | Path) -> Path:
    """A scenario file: a path that exists, or the name of a shipped one (``paper``)."""
    path = Path(text)
    if path.is_file() or (path.exists() and not path.is_dir()):
        return path  # a device or FIFO: the loader says it is not a regular file
    shipped = shipped_scenarios()
    name = path.name[:-5] if path.name.endswith(".yaml") else path.name
    if name in shipped and (not path.exists()) and (len(path.parts) == 1 or
                                                    path.parent.name == "scenarios"):
        return shipped[name]
    shown = str(text) if str(text).isprintable() else repr(str(text))
    raise ScenarioError([f"{shown}: no such scenario file (shipped scenarios: "
                         f"{', '.join(sorted(shipped))})"])


def scenario_robot(path: str | Path) -> str | None:
    """The ``robot:`` a scenario file names (None without one, or for a file that does
    not read: load_scenario then says why)."""
    try:
        doc = located.load(Path(path), "scenario")
    except InputError:
        return None
    data = doc.data
    robot = data.get("robot") if isinstance(data, dict) else None
    return str(robot) if isinstance(robot, str) else None


def load_scenario(path: str | Path, pkg: Package) -> Scenario:
    """Read and check a scenario for ``pkg``; ScenarioError lists every problem."""
    path = Path(path)
    try:
        doc = located.load(path, "scenario")
    except InputError as exc:
        raise ScenarioError(exc.problems) from None
    r = Reader(doc)
    if r.chk.mapping(doc.data, (), TOP_KEYS) is None:
        raise ScenarioError(r.problems)
    plant = pkg.plant
    name, ts, duration = read_header(r, path, pkg)
    traj = read_trajectory(r, pkg, ts)
    A_D, A_K = np.asarray(plant.A_D, float), np.asarray(plant.A_K, float)
    r.table(("estimates",), ESTIMATE_KEYS)  # checked for unknown keys; read below
    a_d0 = read_estimates(r, "a_d", A_D, pkg.a_d_names, pkg.a_d_kinds, pkg)
    a_k0 = read_estimates(r, "a_k", A_K, pkg.a_k_names, [], pkg)
    safety = read_safety(r, A_D, A_K)
    popts = r.table(("plant",), PLANT_KEYS)
    tau_max, given = read_torque_limits(r, pkg, popts)
    configs, pending = read_gains(r, pkg, Common(ts, a_d0, a_k0, safety, tau_max))
    opts = read_plant_options(r, pkg, popts, tau_max, given)
    init = read_initial_state(r, pkg.n)
    stop = r.number(r.table(("stop",), STOP_KEYS), "position_error", ("stop",), 0.5,
                    minimum=0.0, strict=True)
    if r.problems:
        raise ScenarioError(r.problems)
    q0, q_dot0 = start_state(r, plant, traj, init)
    within_limits(r, pkg, q0)
    warnings = holds_against_gravity(pkg, plant, q0, tau_max, opts.payload_delta)
    path_in_reach(r, plant, traj, q0, duration, pkg.manifest["joints"])
    box_holds_estimates(r, configs)
    if r.problems:
        raise ScenarioError(r.problems)
    auto_k = {kind for kind, forms in pending.items() if "K" in forms}
    if any(pending.values()):
        configs = resolve(r, pkg, configs, pending, traj, q0, duration, ts)
    warnings += gains_against_friction(pkg, configs, ts, auto_k)
    return Scenario(name=str(name), path=path, ts=ts, duration=duration, trajectory=traj,
                    q0=q0, q_dot0=q_dot0, configs=configs, plant=opts,
                    stop_position_error=stop, warnings=warnings)
