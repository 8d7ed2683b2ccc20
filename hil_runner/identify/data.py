"""Identification data: t, q, tau (q_dot if measured) from run folders (log.npz), a
CSV or a MATLAB .mat file, checked, then filtered forwards and backwards (zero phase)
and differentiated for q_dot and q_ddot, and decimated.

A CSV has a header row naming its columns: ``t`` (s), ``q1`` ... ``qn`` (rad, m for a
prismatic joint), ``tau1`` ... ``taun`` (N m, N) and optionally ``q_dot1`` ...
``q_dotn`` and, for instrumental variables, the reference motion ``q_ref1`` ...
``q_refn``; other columns are ignored.

The reference (``reference=True``) is a noise-free motion close to the measured one,
the instruments of IV: a run's is the motion that tracks its scenario's x_d exactly
(q_d itself for a Fourier trajectory on an arm with as many joints as task
coordinates; on a redundant arm, whose joints x_d does not fix, the run's closed loop
re-run in SIL with ideal sensors), a CSV's its q_ref columns, filtered and
differentiated as q is.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError
from .choices import BAND_FACTOR, BAND_POWER, CUTOFF_SHARE

MAX_CSV = 512 << 20  # bytes
PAD_CONSTANTS = 6  # the filters' padding, in samples per cutoff period (fs / cutoff)
# parallel filtering: q is filtered at Q_FACTOR times the cutoff (at most Q_LIMIT of the
# sampling rate) for the regressor, whose columns then go through tau's filter
Q_FACTOR, Q_LIMIT = 3.0, 0.4


@dataclass
class FullRate:
    """One source's states at every sample (q filtered at its own, higher cutoff), for
    the regressor's parallel filtering (solve.regressor): H at every sample, each column
    through tau's filter (``cutoff``), then the kept samples."""

    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    fs: float
    cutoff: float
    keep: slice


@dataclass
class Samples:
    """What identification reads: one row per sample."""

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    tau: np.ndarray
    sources: list[str]
    # the reference motion (q, q_dot, q_ddot) at the same times, for IV; None unless asked
    reference: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    # per source: the cutoff (Hz) and decimation step it was read with, and which
    # signals: "sensed" (a run's sensors), "simulated" (a run without sensor models:
    # the plant's exact state) or "file"
    filtering: list[tuple[float, int, str]] = field(default_factory=list)
    # per source: its number of kept samples and the correlation of white noise, once
    # filtered, from one kept sample to the k-th next (noise_correlation; [1.0] when
    # unknown: taken as white)
    correlation: list[tuple[int, np.ndarray]] = field(default_factory=list)
    # per source, for the regressor's parallel filtering; empty: H at the kept samples'
    # q, q_dot, q_ddot as they are (samples made by hand)
    full: list[FullRate] = field(default_factory=list)

    @property
    def count(self) -> int:
        return len(self.t)


def _checked(name: str, t: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    if len(t) < 8:
        raise RunnerError(f"{name}: {len(t)} samples: identification needs many more "
                          "(thousands, over a motion that excites every parameter)")
    bad = [k for k, v in {"t": t, **cols}.items() if not np.all(np.isfinite(v))]
    if bad:
        rows = np.flatnonzero(~np.isfinite(np.column_stack([t, *cols.values()])).all(axis=1))
        raise RunnerError(f"{name}: non-finite values (NaN or Inf) in {', '.join(bad)}, "
                          f"first at row {int(rows[0]) + 1}: remove or fill those rows")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0])
        raise RunnerError(f"{name}: t does not increase at row {i + 2} ({t[i]:g} s, then "
                          f"{t[i + 1]:g} s): sort the samples by time")
    if np.max(dt) > 1.5 * np.median(dt) + 1e-12:
        raise RunnerError(f"{name}: t is not evenly sampled (steps {np.min(dt):g} to "
                          f"{np.max(dt):g} s): the filters need a fixed rate; resample it")


def held_mean(tau: np.ndarray) -> np.ndarray:
    """The torque acting about each sample of a log whose tau_k is held over [t_k,
    t_k + ts] (zero-order hold, a run's): (tau_{k-1} + tau_k) / 2; taking tau_k for it
    is a half-period lag (4 % bias on planar3's p4, 0.03 % with the mean)."""
    out = np.array(tau, dtype=float)
    out[1:] = 0.5 * (out[1:] + out[:-1])
    return out


def _from_run(path: Path, pkg: Package) -> tuple:
    """t, q, q_dot, the held torque's mean and the run's summary: what the sensors read
    where the run's scenario has sensor noise or encoders (q_sensed, q_dot_sensed,
    tau_sensed), as a real arm's log would hold, else the simulated truth."""
    from ..report.output import load_run

    summary, log = load_run(path)
    if "q_sensed" in log:
        tau = log.get("tau_sensed", log["tau"])
        return log["t"], log["q_sensed"], log["q_dot_sensed"], held_mean(tau), summary, \
            "sensed"
    if summary.get("robot") != pkg.name:
        raise RunnerError(f"{path} is a run of {summary.get('robot')!r}, not of "
                          f"{pkg.name!r}: identify each arm from its own runs")
    sha = summary.get("spec_sha256")
    if sha is not None and sha != pkg.manifest["spec_sha256"]:
        raise RunnerError(f"{path} was run with another spec of {pkg.name} (sha256 "
                          f"{sha[:12]} against the package's "
                          f"{pkg.manifest['spec_sha256'][:12]})")
    return log["t"], log["q"], log["q_dot"], held_mean(log["tau"]), summary, "simulated"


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


def _from_csv(path: Path, n: int, reference: bool) -> tuple:
    """t, q, q_dot (or None), tau and q_ref (or None) of a CSV."""
    def names(stem: str) -> list[str]:
        return [f"{stem}{i + 1}" for i in range(n)]

    need = ["t", *names("q"), *names("tau"), *(names("q_ref") if reference else [])]
    col = read_columns(path, need, names("q_dot"),
                       f"t, q1..q{n}, tau1..tau{n}, optionally q_dot1..q_dot{n}"
                       + (f"; and for --method iv q_ref1..q_ref{n}" if reference else ""))
    q_dot = np.column_stack([col[c] for c in names("q_dot")]) \
        if all(c in col for c in names("q_dot")) else None
    q_ref = np.column_stack([col[c] for c in names("q_ref")]) if reference else None
    return (col["t"], np.column_stack([col[c] for c in names("q")]), q_dot,
            np.column_stack([col[c] for c in names("tau")]), q_ref)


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


def _from_mat(path: Path, n: int, reference: bool) -> tuple:
    """t, q, q_dot (or None), tau and q_ref (or None) of a MATLAB file: variables t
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
    for k in ("q", "tau", "q_dot", "q_ref"):
        v = _mat_variable(data, k, path)
        if v is None:
            continue
        if v.ndim != 2 or n not in v.shape:
            raise RunnerError(f"{path}: {k} is {'x'.join(map(str, v.shape))}, not N x {n}")
        out[k] = v if v.shape[1] == n and v.shape[0] == len(out["t"]) else v.T
        if out[k].shape != (len(out["t"]), n):
            raise RunnerError(f"{path}: {k} has {out[k].shape[0]} rows for {len(out['t'])} "
                              "times in t")
    return (out["t"], out["q"], out.get("q_dot"), out["tau"],
            out.get("q_ref") if reference else None)


def _run_reference(path: Path, summary: dict, pkg: Package, times: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The motion that tracks the run's scenario's x_d exactly, at ``times``."""
    from ..scenario import Fourier, ScenarioError, load_scenario
    from ..scenario.tuning import tracking_motion

    file = summary.get("scenario_file")
    if not file or not Path(file).is_file():
        raise RunnerError(f"{path}: --method iv takes its instruments from the run's "
                          f"scenario, and its file ({file}) is not there: give the run's "
                          "reference as a CSV's q_ref columns instead")
    try:
        sc = load_scenario(Path(file), pkg)
    except ScenarioError as exc:
        raise RunnerError(f"{path}: its scenario {file} no longer loads ({exc.problems[0]})"
                          ) from None
    if isinstance(sc.trajectory, Fourier) and pkg.n == pkg.m:
        return sc.trajectory.joints(times)
    if pkg.n == pkg.m:
        return tracking_motion(pkg.plant, sc.trajectory, sc.q0, times)
    return _twin(path, summary, pkg, sc, times)


def _twin(path: Path, summary: dict, pkg: Package, sc, times: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The run's closed loop again, in SIL with ideal sensors (no encoder, no noise):
    a redundant arm's joints are not fixed by x_d, the controller moves its null space
    its own way, and a motion of minimum-norm rates that tracks x_d exactly went 0.9
    rad from the PUMA's wrist; this twin follows the PUMA's excitation run to 3e-6 rad
    (with the spec's parameters: a real arm's run is followed as closely as the model
    is right, which the weak-instrument check in IV measures)."""
    from dataclasses import replace

    from ..runs import controller, run

    kind = summary.get("controller")
    if kind not in sc.configs:
        raise RunnerError(f"{path}: its summary names no controller of its scenario "
                          f"({kind!r}), which IV's reference for a redundant arm re-runs: "
                          "give the reference as a CSV's q_ref columns instead")
    ideal = replace(sc, plant=replace(sc.plant, noise={}, tau_noise=None,
                                      encoder_counts=None))
    precision = summary.get("precision") if summary.get("precision") in ("double", "float") \
        else "double"
    log = run(pkg, ideal, controller(pkg, ideal, kind, precision),
              float(times[-1]) + 2 * ideal.ts).log
    if len(log.t) < 2 or log.t[-1] < times[-1]:
        raise RunnerError(f"{path}: the run's scenario, re-run without sensor noise for "
                          "IV's reference, stopped early (it diverged): give the reference "
                          "as a CSV's q_ref columns instead")
    q_ddot = np.gradient(log.q_dot, log.t, axis=0)
    return tuple(np.column_stack([np.interp(times, log.t, v[:, j]) for j in range(pkg.n)])
                 for v in (log.q, log.q_dot, q_ddot))


def lowpass(x: np.ndarray, fs: float, cutoff: float) -> np.ndarray:
    """Fourth-order Butterworth forwards and backwards: no phase lag (SciPy's filtfilt)."""
    from scipy.signal import butter, filtfilt

    b, a = butter(4, cutoff / (fs / 2))
    # padded by odd extension over PAD_CONSTANTS of the filter's time constants: SciPy's
    # default (15 samples) leaves transients in the first and last kept accelerations
    # (docs/identify.md, "Choices, measured")
    pad = min(int(math.ceil(PAD_CONSTANTS * fs / cutoff)), len(x) - 1)
    return filtfilt(b, a, x, axis=0, padlen=pad)


def noise_correlation(fs: float, cutoff: float, step: int) -> np.ndarray:
    """rho_k, k = 0, 1, ...: the correlation between white noise's filtered values (the
    filter of lowpass) k kept samples apart, decimated by ``step``, until it falls under
    1e-6. Zero-phase, the filter's impulse response h is symmetric and the filtered
    noise's autocorrelation is sum_i h_i h_(i+m); decimating by fs / (2 cutoff) leaves
    rho_1 = 0.1 (a fit's deviations that take the samples as independent came out 5 %
    small on the UR5's excitation), by 1 rho_1 = 1 - 1e-3."""
    span = int(math.ceil(40 * fs / cutoff)) + 1  # the response's tail is under 1e-9 there
    impulse = np.zeros(2 * span + 1)
    impulse[span] = 1.0
    h = lowpass(impulse, fs, cutoff)
    r0 = float(h @ h)
    rho = [1.0]
    for k in range(1, 2 * span // step + 1):
        m = k * step
        r = float(h[:-m] @ h[m:]) / r0
        if abs(r) < 1e-6:
            break
        rho.append(r)
    return np.array(rho)


def _rates(q: np.ndarray, t: np.ndarray, fs: float, cutoff: float,
           q_dot: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q filtered, and q_dot (filtered where measured, else differentiated) and q_ddot
    differentiated from it."""
    qf = lowpass(q, fs, cutoff)
    qdf = lowpass(q_dot, fs, cutoff) if q_dot is not None else np.gradient(qf, t, axis=0)
    return qf, qdf, np.gradient(qdf, t, axis=0)


def motion_bandwidth(q: np.ndarray, fs: float) -> float:
    """The frequency (Hz) under which BAND_POWER of the motion's power lies: q less its
    mean and linear trend, over every joint (the noise of an encoder or a sensor is
    white and weak, the motion strong and slow)."""
    n = len(q)
    x = np.arange(n) - (n - 1) / 2
    with np.errstate(all="ignore"):  # values near 1e308 overflow: reported as no band
        q = q - q.mean(axis=0)
        q = q - np.outer(x, (x @ q) / max(float(x @ x), 1e-300))
        power = np.sum(np.abs(np.fft.rfft(q, axis=0)) ** 2, axis=1)[1:]
    if not power.size or not np.isfinite(power.sum()) or power.sum() <= 0:
        return fs / 2
    k = int(np.searchsorted(np.cumsum(power) / power.sum(), BAND_POWER)) + 1
    return k * fs / n


def default_cutoff(q: np.ndarray, fs: float) -> float:
    """choices.CUTOFF_RULE: a cutoff tied to the sampling rate alone (100 Hz at 1 kHz)
    lets a 2^16-count encoder's steps, differentiated twice, swamp a slow motion's
    accelerations (docs/identify.md, "Choices, measured")."""
    return float(min(CUTOFF_SHARE * fs,
                     max(BAND_FACTOR * motion_bandwidth(q, fs), 50 * fs / len(q))))


def load_samples(sources: list[Path], pkg: Package, cutoff: float | None = None,
                 decimate: int | None = None, reference: bool = False) -> Samples:
    """The samples of every source, each filtered (cutoff Hz; default_cutoff's) and
    differentiated on its own, then decimated and stacked.

    Decimation (default: by fs / (2 cutoff), Gautier's parallel decimation) keeps about
    one sample per filter correlation time; what correlation of the filtered noise is
    left between kept samples (noise_correlation) the fits' standard deviations take
    into account (ignored, they came out 2.2 times too small without decimating at fs /
    cutoff = 10, 5 % small with it)."""
    if decimate is not None and decimate < 1:
        raise RunnerError("--decimate must be at least 1")
    try:
        import scipy.signal  # noqa: F401
    except ImportError:
        raise RunnerError("identify filters with SciPy: pip install scipy") from None
    parts, filtering, correlation, full = [], [], [], []
    for src in sources:
        src = Path(src)
        q_ref = summary = None
        read = "file"
        if src.is_dir():
            t, q, q_dot, tau, summary, read = _from_run(src, pkg)
        elif src.is_file() and src.suffix.lower() == ".mat":
            t, q, q_dot, tau, q_ref = _from_mat(src, pkg.n, reference)
        elif src.is_file():
            t, q, q_dot, tau, q_ref = _from_csv(src, pkg.n, reference)
        else:
            raise RunnerError(f"{src}: no such run folder, CSV or .mat file")
        cols = {"q": q, "tau": tau, **({"q_dot": q_dot} if q_dot is not None else {}),
                **({"q_ref": q_ref} if q_ref is not None else {})}
        _checked(str(src), np.asarray(t, float), cols)
        fs = 1.0 / float(np.median(np.diff(t)))
        fc = cutoff or default_cutoff(q, fs)
        if not 0 < fc < fs / 2:
            raise RunnerError(f"--cutoff {fc:g} Hz: between 0 and half the sampling rate "
                              f"({fs / 2:g} Hz) of {src}")
        # parallel filtering (Gautier's): the regressor of q filtered well above the
        # cutoff, each of its columns then through tau's filter, so both sides of tau =
        # H a go through the same linear filter. H of q filtered at the cutoff itself
        # misses what the filter does to products of the motion (the UR5's excitation:
        # 0.1-0.6 of the filtered torque noise per joint, which the WLS weights took for
        # noise; 0.01-0.08 this way, exact q)
        fq = max(fc, min(Q_FACTOR * fc, Q_LIMIT * fs))
        with np.errstate(all="ignore"):  # values near 1e308 overflow: refused just below
            qf, qdf, qddf = _rates(q, t, fs, fq, q_dot)
            tauf = lowpass(tau, fs, fc)
        if not all(np.all(np.isfinite(v)) for v in (qf, qdf, qddf, tauf)):
            raise RunnerError(f"{src}: q or tau overflow when filtered and differentiated "
                              "(values near 1e308?): give them in SI units (rad, m, N m)")
        # the filters' edges ring: drop a few time constants at each end
        edge = min(len(t) // 4, int(math.ceil(2 * fs / fc)))
        step = decimate or max(1, int(round(fs / (2 * fc))))
        filtering.append((float(fc), int(step), read))
        keep = slice(edge, len(t) - edge, step)
        correlation.append((len(t[keep]), noise_correlation(fs, fc, step)))
        ref = ()
        if reference and q_ref is not None:
            ref = tuple(v[keep] for v in _rates(q_ref, t, fs, fc))
        elif reference:
            ref = _run_reference(src, summary, pkg, t[keep])
        full.append(FullRate(qf, qdf, qddf, fs, float(fc), keep))
        parts.append((t[keep], qf[keep], qdf[keep], qddf[keep], tauf[keep], *ref))
    t, q, qd, qdd, tau = (np.concatenate([p[i] for p in parts]) for i in range(5))
    ref = tuple(np.concatenate([p[i] for p in parts]) for i in range(5, 8)) \
        if reference else None
    return Samples(t, q, qd, qdd, tau, [str(s) for s in sources], ref, filtering,
                   correlation, full)
