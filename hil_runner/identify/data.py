"""Identification data: t, q, tau (q_dot if measured) from run folders (log.npz) or a
CSV, checked, then filtered forwards and backwards (zero phase) and differentiated for
q_dot and q_ddot, and decimated.

A CSV has a header row naming its columns: ``t`` (s), ``q1`` ... ``qn`` (rad, m for a
prismatic joint), ``tau1`` ... ``taun`` (N m, N) and optionally ``q_dot1`` ...
``q_dotn``; other columns are ignored.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..package import Package, RunnerError

MAX_CSV = 512 << 20  # bytes


@dataclass
class Samples:
    """What identification reads: one row per sample."""

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    tau: np.ndarray
    sources: list[str]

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


def _from_run(path: Path, pkg: Package) -> tuple[np.ndarray, ...]:
    from ..report.output import load_run

    summary, log = load_run(path)
    if summary.get("robot") != pkg.name:
        raise RunnerError(f"{path} is a run of {summary.get('robot')!r}, not of "
                          f"{pkg.name!r}: identify each arm from its own runs")
    sha = summary.get("spec_sha256")
    if sha is not None and sha != pkg.manifest["spec_sha256"]:
        raise RunnerError(f"{path} was run with another spec of {pkg.name} (sha256 "
                          f"{sha[:12]} against the package's "
                          f"{pkg.manifest['spec_sha256'][:12]})")
    # a run's tau_k is held over [t_k, t_k + ts] (zero-order hold): what acts about
    # t_k is the mean of the torques either side, (tau_{k-1} + tau_k) / 2; taking
    # tau_k for it is a half-period lag (4 % bias on planar3's p4, 0.03 % without it)
    tau = np.array(log["tau"], dtype=float)
    tau[1:] = 0.5 * (tau[1:] + tau[:-1])
    return log["t"], log["q"], log["q_dot"], tau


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


def _from_csv(path: Path, n: int) -> tuple[np.ndarray, ...]:
    def names(stem: str) -> list[str]:
        return [f"{stem}{i + 1}" for i in range(n)]

    col = read_columns(path, ["t", *names("q"), *names("tau")], names("q_dot"),
                       f"t, q1..q{n}, tau1..tau{n}, optionally q_dot1..q_dot{n}")
    q_dot = np.column_stack([col[c] for c in names("q_dot")]) \
        if all(c in col for c in names("q_dot")) else None
    return (col["t"], np.column_stack([col[c] for c in names("q")]), q_dot,
            np.column_stack([col[c] for c in names("tau")]))


def _lowpass(x: np.ndarray, fs: float, cutoff: float) -> np.ndarray:
    """Fourth-order Butterworth forwards and backwards: no phase lag (SciPy's filtfilt)."""
    from scipy.signal import butter, filtfilt

    b, a = butter(4, cutoff / (fs / 2))
    pad = min(3 * max(len(a), len(b)), len(x) - 1)
    return filtfilt(b, a, x, axis=0, padlen=pad)


def load_samples(sources: list[Path], pkg: Package, cutoff: float | None = None,
                 decimate: int | None = None) -> Samples:
    """The samples of every source, each filtered (cutoff Hz; default a tenth of the
    sampling rate) and differentiated on its own, then decimated and stacked.

    Decimation (default: by fs / (2 cutoff), Gautier's parallel decimation) keeps about
    one sample per filter correlation time: the filtered noise of neighbouring samples
    is correlated, and least squares' standard deviations assume it is not (without
    decimating they came out 2.2 times too small at fs / cutoff = 10)."""
    if decimate is not None and decimate < 1:
        raise RunnerError("--decimate must be at least 1")
    try:
        import scipy.signal  # noqa: F401
    except ImportError:
        raise RunnerError("identify filters with SciPy: pip install scipy") from None
    parts = []
    for src in sources:
        src = Path(src)
        if src.is_dir():
            t, q, q_dot, tau = _from_run(src, pkg)
        elif src.is_file():
            t, q, q_dot, tau = _from_csv(src, pkg.n)
        else:
            raise RunnerError(f"{src}: no such run folder or CSV file")
        cols = {"q": q, "tau": tau, **({"q_dot": q_dot} if q_dot is not None else {})}
        _checked(str(src), np.asarray(t, float), cols)
        fs = 1.0 / float(np.median(np.diff(t)))
        fc = cutoff or fs / 10
        if not 0 < fc < fs / 2:
            raise RunnerError(f"--cutoff {fc:g} Hz: between 0 and half the sampling rate "
                              f"({fs / 2:g} Hz) of {src}")
        qf = _lowpass(q, fs, fc)
        qdf = _lowpass(q_dot, fs, fc) if q_dot is not None else np.gradient(qf, t, axis=0)
        qddf = np.gradient(qdf, t, axis=0)
        tauf = _lowpass(tau, fs, fc)  # the same filter on both sides of tau = H a
        # the filters' edges ring: drop a few time constants at each end
        edge = min(len(t) // 4, int(math.ceil(2 * fs / fc)))
        step = decimate or max(1, int(round(fs / (2 * fc))))
        keep = slice(edge, len(t) - edge, step)
        parts.append((t[keep], qf[keep], qdf[keep], qddf[keep], tauf[keep]))
    t, q, qd, qdd, tau = (np.concatenate([p[i] for p in parts]) for i in range(5))
    return Samples(t, q, qd, qdd, tau, [str(s) for s in sources])
