"""The variables of a package's FMUs, from its manifest: one ``Variable`` per scalar, in
the order of modelDescription.xml, each with its value reference, causality,
variability, unit and start value.

Value references are per type: Real variables index the FMU's real array, Integer
variables its integer array, each from 0 (FMI 2.0 lets the types share numbers).
Vectors are written as FMI's structured names, ``q[1]``; the config's matrices as
``K[i,j]`` in the controller's column-major order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from contract.manifest import CONFIG_UNITS, DEFAULT_TS, GAIN_FIELDS, NO_BOUND
from contract.task import unit as task_unit

# units a variable may carry, as FMI 2.0 UnitDefinitions: name -> SI base exponents
UNITS = {
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "kg": {"kg": 1}, "s": {"s": 1}, "1/s": {"s": -1},
    "N/m": {"kg": 1, "s": -2}, "N.s/m": {"kg": 1, "s": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
}
# the config's units where they are one of UNITS (the others stay in the description)
_CONFIG_UNIT = {"s": "s", "1/s": "1/s", "N m s/rad": "N.m.s/rad", "N/m": "N/m",
                "N s/m": "N.s/m", "N m": "N.m"}


@dataclass
class Variable:
    name: str
    type: str  # Real | Integer
    vr: int
    causality: str  # input | output | parameter
    variability: str  # continuous | discrete | fixed | tunable
    description: str
    unit: str | None = None
    start: float | int | None = None
    initial: str | None = None  # exact | calculated (None: the FMI default)
    index: int = 0  # 1-based position in ModelVariables (ModelStructure refers to it)
    meta: dict = field(default_factory=dict)


class _Table:
    def __init__(self) -> None:
        self.vars: list[Variable] = []
        self.count = {"Real": 0, "Integer": 0}
        self.blocks: dict[str, tuple[str, int, int]] = {}  # name -> (type, first vr, size)

    def add(self, block: str, names: list[str], type_: str, causality: str,
            variability: str, description: str, unit: str | None = None,
            starts: list | None = None, initial: str | None = None) -> None:
        first = self.count[type_]
        self.blocks[block] = (type_, first, len(names))
        for i, nm in enumerate(names):
            self.vars.append(Variable(
                nm, type_, self.count[type_], causality, variability, description, unit,
                None if starts is None else starts[i], initial, len(self.vars) + 1))
            self.count[type_] += 1


def _vector(name: str, size: int) -> list[str]:
    return [f"{name}[{i + 1}]" for i in range(size)]


def _each(name: str, words: list[str]) -> list[str]:
    return [f"{name}[{i + 1}]" for i in range(len(words))]


def plant_variables(man: dict) -> _Table:
    """tau in; q, q_dot, x, x_dot out; the initial state and the payload change as
    fixed parameters."""
    n, task = man["n"], man["task"]
    units = [task_unit(w) for w in task]
    rates = {"m": "m/s", "rad": "rad/s"}
    t = _Table()
    t.add("tau", _vector("tau", n), "Real", "input", "continuous",
          "joint torque, held over the step", "N.m", [0.0] * n)
    t.add("q", _vector("q", n), "Real", "output", "continuous", "joint position", "rad")
    t.add("q_dot", _vector("q_dot", n), "Real", "output", "continuous", "joint velocity",
          "rad/s")
    # one block per task coordinate keeps each one's own unit
    for i, w in enumerate(task):
        t.add(f"x{i}", [f"x[{i + 1}]"], "Real", "output", "continuous",
              f"task coordinate {w}", units[i])
    for i, w in enumerate(task):
        t.add(f"x_dot{i}", [f"x_dot[{i + 1}]"], "Real", "output", "continuous",
              f"rate of task coordinate {w}", rates[units[i]])
    t.add("q0", _vector("q0", n), "Real", "parameter", "fixed", "initial joint position",
          "rad", [0.0] * n)
    t.add("q_dot0", _vector("q_dot0", n), "Real", "parameter", "fixed",
          "initial joint velocity", "rad/s", [0.0] * n)
    t.add("payload_delta", ["payload_delta"], "Real", "parameter", "fixed",
          "mass added to the spec's payload", "kg", [0.0])
    return t


def _matrix(name: str, count: int) -> list[str]:
    """K[i,j] names of a square matrix's entries in column-major order."""
    side = int(round(count ** 0.5))
    return [f"{name}[{k % side + 1},{k // side + 1}]" for k in range(count)]


def default_config(man: dict, kind: int) -> dict[str, list[float] | float | int]:
    """Start values of the controller's parameters: a config the controller accepts
    for any arm, not tuned for one: K = I, no adaptation (Gamma = 0), the true
    parameters as estimates, W = I, the spec's torque limits (NO_BOUND without one).
    Set your gains in the importing tool, or pass ``codegen fmu --config``."""
    n, m = man["n"], len(man["task"])
    p, nk = len(man["a_d"]), len(man["a_k"])

    def eye(k: int) -> list[float]:
        return [1.0 if i % (k + 1) == 0 else 0.0 for i in range(k * k)]

    limits = [j.get("torque_limit") or NO_BOUND for j in man["joints"]]
    return {"kind": kind, "safe_mode": 1, "projection": 0, "ts": DEFAULT_TS, "alpha": 20.0,
            "beta": 0.0, "cond_max": 1e4, "damping": 0.01, "K": eye(n),
            "Gamma_k": [0.0] * (nk * nk), "Gamma_d": [0.0] * (p * p), "W": eye(m),
            "Kp": [0.0] * (m * m), "Kd": [0.0] * (m * m),
            "a_d0": [e["value"] for e in man["a_d"]], "a_k0": [e["value"] for e in man["a_k"]],
            "a_d_min": [-NO_BOUND] * p, "a_d_max": [NO_BOUND] * p,
            "a_k_min": [-NO_BOUND] * nk, "a_k_max": [NO_BOUND] * nk, "tau_max": limits}


# the normalised gains a user tunes (the matrices stay as set): each multiplies one
# matrix, so it scales what the matrix sets (docs/fmu.md, "Tuning")
SCALES = (("K_scale", "multiplies K: the velocity loop's bandwidth (K = omega_v M) scales "
           "with it (> 0)"),
          ("Gamma_d_scale", "multiplies Gamma_d: the dynamic adaptation's rate (>= 0; 0 "
           "holds the estimates)"),
          ("Gamma_k_scale", "multiplies Gamma_k: the kinematic adaptation's rate (>= 0)"))


def controller_variables(man: dict, config: dict) -> _Table:
    """q, q_dot, x, x_dot and the reference in; tau, the flags and the estimates out;
    every config field a parameter (the scalar gains tunable, the rest fixed), and the
    matrices' scales (SCALES) tunable."""
    n, task = man["n"], man["task"]
    units = [task_unit(w) for w in task]
    rates = {"m": ("m/s", "m/s2"), "rad": ("rad/s", "rad/s2")}
    t = _Table()
    t.add("q", _vector("q", n), "Real", "input", "continuous", "measured joint position",
          "rad", [0.0] * n)
    t.add("q_dot", _vector("q_dot", n), "Real", "input", "continuous",
          "measured joint velocity", "rad/s", [0.0] * n)
    for name, what, which in (("x", "measured task coordinate", 0),
                              ("x_dot", "measured rate of task coordinate", 1),
                              ("x_d", "desired task coordinate", 0),
                              ("x_dot_d", "desired rate of task coordinate", 1),
                              ("x_ddot_d", "desired acceleration of task coordinate", 2)):
        for i, w in enumerate(task):
            u = units[i] if which == 0 else rates[units[i]][which - 1]
            t.add(f"{name}{i}", [f"{name}[{i + 1}]"], "Real", "input", "continuous",
                  f"{what} {w}", u, [0.0])
    t.add("tau", _vector("tau", n), "Real", "output", "discrete",
          "joint torque of the last step (eq. 10)", "N.m", [0.0] * n, "exact")
    t.add("a_d_hat", _each("a_d_hat", man["a_d"]), "Real", "output", "discrete",
          "dynamic estimate (base parameters of the manifest)", None,
          [float(v) for v in config["a_d0"]], "exact")
    t.add("a_k_hat", _each("a_k_hat", man["a_k"]), "Real", "output", "discrete",
          "kinematic estimate", "m", [float(v) for v in config["a_k0"]], "exact")
    t.add("flags", ["flags"], "Integer", "output", "discrete",
          "fault and event flags of the last step (manifest controller.faults)", None,
          [0], "exact")
    for f in man["controller"]["config_fields"]:
        name, count = f["name"], max(1, f["count"]) if f["array"] else 1
        value = config[name]
        values = list(value) if isinstance(value, list | tuple) else [value]
        if f["array"] and f["count"] == 0:
            continue  # an empty vector (no uncertain length): nothing to set
        if len(values) != count:
            raise ValueError(f"config field {name}: {len(values)} values, want {count}")
        square = f["array"] and " x " in f["doc"]
        names = _matrix(name, count) if square else (_vector(name, count) if f["array"]
                                                      else [name])
        unit = _CONFIG_UNIT.get(CONFIG_UNITS.get(name, "-"))
        if name in ("a_k0", "a_k_min", "a_k_max"):
            unit = "m"
        desc = f["doc"] + ("" if unit or CONFIG_UNITS.get(name, "-") == "-"
                           else f" [{CONFIG_UNITS[name]}]")
        if f["ctype"] == "real":
            # the scalar gains tunable; a matrix is fixed and tuned by its scale below
            tunable = name in GAIN_FIELDS and not f["array"]
            t.add(name, names, "Real", "parameter", "tunable" if tunable else "fixed", desc,
                  unit, [float(v) for v in values])
        else:
            t.add(name, names, "Integer", "parameter", "fixed", desc, None,
                  [int(v) for v in values])
    for name, desc in SCALES:
        t.add(name, [name], "Real", "parameter", "tunable", desc, None, [1.0])
    return t


def used_units(table: _Table) -> dict[str, dict[str, int]]:
    return {u: UNITS[u] for u in sorted({v.unit for v in table.vars if v.unit})}
