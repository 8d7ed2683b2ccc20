"""Where identification data comes from: a run folder's log.npz (its sensors' readings
where it had them), a CSV with a header row, or a MATLAB .mat file; each read into t,
q, q_dot (if measured), tau, checked for shape and finiteness.

A CSV names its columns: ``t`` (s), ``q1`` ... ``qn`` (rad, m for a prismatic joint),
``tau1`` ... ``taun`` (N m, N) and optionally ``q_dot1`` ... ``q_dotn`` and, for
instrumental variables, the reference motion ``q_ref1`` ... ``q_refn``; other columns
are ignored. A CSV with other names (a ROS export's, a controller's) is read through
``--columns`` (column_map), with the scale of its units.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError

MAX_CSV = 512 << 20  # bytes


def checked(name: str, t: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    if len(t) < 8:
        raise RunnerError(f"{name}: {len(t)} samples: identification needs many more "
                          "(thousands, over a motion that excites every parameter)")
    bad = [k for k, v in {"t": t, **cols}.items() if not np.all(np.isfinite(v))]
    if bad:
        rows = np.flatnonzero(~np.isfinite(np.column_stack([t, *cols.values()])).all(axis=1))
        raise RunnerError(f"{name}: non-finite values (NaN or Inf) in {', '.join(bad)}, "
                          f"first at row {int(rows[0]) + 1}: remove or fill those rows")
    # uneven steps, repeated stamps and gaps are logs.regular's


def held_mean(tau: np.ndarray) -> np.ndarray:
    """The torque acting about each sample of a log whose tau_k is held over [t_k,
    t_k + ts] (zero-order hold, a run's): (tau_{k-1} + tau_k) / 2; taking tau_k for it
    is a half-period lag (4 % bias on planar3's p4, 0.03 % with the mean)."""
    out = np.array(tau, dtype=float)
    out[1:] = 0.5 * (out[1:] + out[:-1])
    return out


def from_run(path: Path, pkg: Package) -> tuple:
    """t, q, q_dot, the held torque's mean and the run's summary: what the sensors read
    where the run's scenario has sensor noise or encoders (q_sensed, q_dot_sensed,
    tau_sensed), as a real arm's log would hold, else the simulated truth."""
    summary, log = run_of(path, pkg, "identify")
    sensed = "q_sensed" in log
    need = ["t", *(("q_sensed", "q_dot_sensed") if sensed else ("q", "q_dot")), "tau"]
    missing = [k for k in need if k not in log]
    if missing:
        raise RunnerError(f"{path}/log.npz lacks {', '.join(missing)}: not a whole run "
                          "folder (write it again with hil-run sil, pil or hil)")
    if sensed:
        tau = log.get("tau_sensed", log["tau"])
        return log["t"], log["q_sensed"], _velocity(summary, log), held_mean(tau), summary, \
            "sensed"
    return log["t"], log["q"], log["q_dot"], held_mean(log["tau"]), summary, "simulated"


def run_of(path: Path, pkg: Package, what: str) -> tuple[dict, dict[str, np.ndarray]]:
    """A run folder's summary and log, refused unless it is a run of ``pkg``'s arm and
    spec with one column a joint: ``what`` (identify, calibrate) says whose runs to use."""
    from ..report.output import load_run

    summary, log = load_run(path)
    if summary.get("robot") != pkg.name:
        raise RunnerError(f"{path} is a run of {summary.get('robot')!r}, not of "
                          f"{pkg.name!r}: {what} each arm from its own runs")
    sha = summary.get("spec_sha256")
    if sha is not None and sha != pkg.manifest["spec_sha256"]:
        raise RunnerError(f"{path} was run with another spec of {pkg.name} (sha256 "
                          f"{str(sha)[:12]} against the package's "
                          f"{pkg.manifest['spec_sha256'][:12]})")
    if log["q"].shape[1] != pkg.n:
        raise RunnerError(f"{path}/log.npz: q has {log['q'].shape[1]} columns, {pkg.name} "
                          f"{pkg.n} joints: damaged; rerun the run")
    return summary, log


def _velocity(summary: dict, log) -> np.ndarray | None:
    """A run's q_dot as identify reads it: q_dot_sensed where the run had a velocity
    sensor (noise.q_dot) or none on q either; None (q_sensed differentiated, as a real
    arm's log of joint angles alone is) where its q went through an encoder or noise
    and its q_dot did not: the controller was given the exact rate there, which no
    real log holds, and identification from those runs never met noisy positions."""
    sensors = summary.get("sensors")
    if not isinstance(sensors, dict):
        return log["q_dot_sensed"]  # a run written before the summary said its sensors
    noise = sensors.get("noise") or {}
    rate = np.any(np.asarray(noise.get("q_dot", 0.0), float) > 0)
    position = sensors.get("encoder_counts") or np.any(np.asarray(noise.get("q", 0.0),
                                                                  float) > 0)
    return None if position and not rate else log["q_dot_sensed"]


def read_columns(path: Path, need: list[str], optional: list[str] = (),
                 header: str = "") -> dict[str, np.ndarray]:
    """The named columns of a CSV with a header row (identification's and calibration's
    input): every one of ``need``, and those of ``optional`` the header has; other
    columns are not read. ``header``: what the header should name, for the message."""
    try:
        if path.stat().st_size > MAX_CSV:
            raise RunnerError(f"{path}: larger than {MAX_CSV >> 20} MiB")
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeError, csv.Error) as exc:
        raise RunnerError(f"{path}: not a readable CSV ({exc})") from None
    if not rows:
        raise RunnerError(f"{path}: empty")
    head = [h.strip() for h in rows[0]]
    missing = [c for c in need if c not in head]
    if missing:
        raise RunnerError(f"{path}: missing columns {', '.join(missing)} (a header row with "
                          f"{header or ', '.join(need)})")
    names = list(need) + [c for c in optional if c in head]
    idx = [head.index(c) for c in names]
    try:
        data = np.array([[float(r[i]) for i in idx] for r in rows[1:]
                         if any(cell.strip() for cell in r)], dtype=float)
    except (ValueError, IndexError) as exc:
        raise RunnerError(f"{path}: a row that is not numbers or is short ({exc})") from None
    if data.ndim != 2 or not len(data):
        raise RunnerError(f"{path}: no data rows under the header")
    return {c: data[:, i] for i, c in enumerate(names)}


def from_csv(path: Path, n: int, reference: bool,
             columns: dict[str, tuple[str, float]] | None = None) -> tuple:
    """t, q, q_dot (or None), tau and q_ref (or None) of a CSV; ``columns``: the file's
    column for each of our names and the scale that takes it to SI units
    (column_map)."""
    def names(stem: str) -> list[str]:
        return [f"{stem}{i + 1}" for i in range(n)]

    columns = columns or {}

    def theirs(ours: list[str]) -> list[str]:
        return [columns.get(c, (c, 1.0))[0] for c in ours]

    ours_need = ["t", *names("q"), *names("tau"), *(names("q_ref") if reference else [])]
    need = theirs(ours_need)
    optional = theirs(names("q_dot"))
    col = read_columns(path, list(dict.fromkeys(need)), optional,
                       (", ".join(need[:3]) + ", ..." if columns else
                        f"t, q1..q{n}, tau1..tau{n}, optionally q_dot1..q_dot{n}")
                       + (f"; and for --method iv q_ref1..q_ref{n}" if reference else ""))

    def get(c: str) -> np.ndarray:
        name, scale = columns.get(c, (c, 1.0))
        return col[name] * scale

    q_dot = np.column_stack([get(c) for c in names("q_dot")]) \
        if all(c in col for c in optional) else None
    q_ref = np.column_stack([get(c) for c in names("q_ref")]) if reference else None
    return (get("t"), np.column_stack([get(c) for c in names("q")]), q_dot,
            np.column_stack([get(c) for c in names("tau")]), q_ref)


UNITS = {"deg": math.pi / 180, "milli": 1e-3, "micro": 1e-6}
OURS = re.compile(r"t|(q|q_dot|tau|q_ref)([1-9][0-9]*)")


def column_map(items: list[str], n: int, joints: list[str]) -> dict[str, tuple[str, float]]:
    """``--columns`` items (each ``OURS=THEIRS[*SCALE]``, several in one item apart by
    commas) as {our name: (their column, scale)}. OURS: t, q<i>, q_dot<i>, tau<i> or
    q_ref<i>; ``{i}`` (1..n) and ``{joint}`` (the spec's joint name) on both sides
    expand to one entry per joint. SCALE: a number, or deg (degrees to radians), milli
    (1e-3: ms, mrad, mN m), micro (1e-6); it multiplies the column."""
    out: dict[str, tuple[str, float]] = {}
    for item in (p.strip() for text in items for p in text.split(",")):
        if not item:
            continue
        ours, eq, rest = item.partition("=")
        ours, rest = ours.strip(), rest.strip()
        if not eq or not ours or not rest:
            raise RunnerError(f"--columns {item!r}: write OURS=THEIRS[*SCALE], e.g. "
                              "t=stamp*milli or q{i}=pos_{joint}*deg")
        scale = 1.0
        name, star, unit = rest.rpartition("*")
        if star:
            try:
                scale = UNITS[unit.strip()] if unit.strip() in UNITS else float(unit)
            except ValueError:
                raise RunnerError(f"--columns {item!r}: scale {unit!r} is neither a number "
                                  f"nor one of {', '.join(UNITS)}") from None
            if not math.isfinite(scale) or scale == 0:
                raise RunnerError(f"--columns {item!r}: the scale must be a finite number "
                                  "other than 0")
            rest = name.strip()
        per_joint = "{i}" in ours or "{joint}" in ours
        for i in (range(1, n + 1) if per_joint else [None]):
            o, th = ours, rest
            if i is not None:
                o = o.replace("{i}", str(i)).replace("{joint}", joints[i - 1])
                th = th.replace("{i}", str(i)).replace("{joint}", joints[i - 1])
            m = OURS.fullmatch(o)
            if not m or (m.group(2) and int(m.group(2)) > n):
                raise RunnerError(f"--columns {item!r}: {o!r} is none of t, q1..q{n}, "
                                  f"q_dot1..q_dot{n}, tau1..tau{n}, q_ref1..q_ref{n}")
            out[o] = (th, scale)
    return out


def _mat_variable(data: dict, name: str, path: Path):
    """A variable of a .mat file: a plain matrix, or a struct's ``data`` field (the
    layout of a run's log.mat: q.data, with q.time)."""
    v = data.get(name)
    if v is None:
        return None
    if isinstance(v, np.ndarray) and v.dtype.names and "data" in v.dtype.names:
        v = v["data"].ravel()[0]
    try:
        return np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise RunnerError(f"{path}: variable {name} is not numeric") from None


def from_mat(path: Path, n: int, reference: bool) -> tuple:
    """t, q, q_dot (or None), tau, q_ref (or None) and the signals read (as
    from_run's, for hil-run's own log.mat; else "file") of a MATLAB file: variables t
    (N), q and tau (N x n), optionally q_dot and q_ref (N x n); or structs of them with
    a data field (q.data, and t from q.time where there is no t)."""
    try:
        from scipy.io import loadmat
        from scipy.io.matlab import MatReadError
    except ImportError:
        raise RunnerError("reading .mat files takes SciPy: pip install scipy") from None
    try:
        if path.stat().st_size > MAX_CSV:
            raise RunnerError(f"{path}: larger than {MAX_CSV >> 20} MiB")
        data = loadmat(path)
    except RunnerError:
        raise
    except (OSError, MatReadError) as exc:
        raise RunnerError(f"{path}: not a readable .mat file ({exc})") from None
    except Exception as exc:  # noqa: BLE001  (SciPy's reader raises what it meets in
        # broken bytes: IndexError, ValueError, TypeError, ...; each is "not a .mat")
        raise RunnerError(f"{path}: not a readable .mat file ({type(exc).__name__}: "
                          f"{exc})") from None
    need = ["q", "tau", *(["q_ref"] if reference else [])]
    missing = [k for k in need if k not in data]
    t = _mat_variable(data, "t", path)
    if t is None and "q" in data and isinstance(data["q"], np.ndarray) \
            and data["q"].dtype.names and "time" in data["q"].dtype.names:
        t = np.asarray(data["q"]["time"].ravel()[0], dtype=float)
    if t is None:
        missing.insert(0, "t")
    if missing:
        raise RunnerError(f"{path}: missing variables {', '.join(missing)} (t: N samples; "
                          f"q, tau{', q_ref' if reference else ''}: N x {n}; optionally "
                          "q_dot)")
    out = {"t": t.ravel()}
    # hil-run's own log.mat (it holds ts and the true a_d): read as its run folder is,
    # what the sensors read where it has them and the held torque's mean
    own = "ts" in data and "a_d_true" in data
    names = {"q": "q", "tau": "tau", "q_dot": "q_dot", "q_ref": "q_ref"}
    if own and "q_sensed" in data:
        names.update(q="q_sensed", q_dot="q_dot_sensed",
                     tau="tau_sensed" if "tau_sensed" in data else "tau")
    for k in ("q", "tau", "q_dot", "q_ref"):
        v = _mat_variable(data, names[k], path)
        if v is None:
            continue
        if v.ndim != 2 or n not in v.shape:
            raise RunnerError(f"{path}: {k} is {'x'.join(map(str, v.shape))}, not N x {n}")
        out[k] = v if v.shape[1] == n and v.shape[0] == len(out["t"]) else v.T
        if out[k].shape != (len(out["t"]), n):
            raise RunnerError(f"{path}: {k} has {out[k].shape[0]} rows for {len(out['t'])} "
                              "times in t")
    tau = held_mean(out["tau"]) if own else out["tau"]
    read = ("sensed" if "q_sensed" in data else "simulated") if own else "file"
    return (out["t"], out["q"], out.get("q_dot"), tau,
            out.get("q_ref") if reference else None, read)
