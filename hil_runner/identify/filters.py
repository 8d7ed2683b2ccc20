"""The zero-phase low-pass filter identification reads its signals through, the
correlation it leaves in the noise of the samples kept, the derivatives of q, and the
default cutoff from the motion's bandwidth."""

from __future__ import annotations

import math

import numpy as np

from .choices import BAND_FACTOR, BAND_POWER, CUTOFF_SHARE

PAD_CONSTANTS = 6  # the filters' padding, in samples per cutoff period (fs / cutoff)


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


def rates(q: np.ndarray, t: np.ndarray, fs: float, cutoff: float,
           q_dot: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q filtered, and q_dot (filtered where measured, else differentiated) and q_ddot
    differentiated from it."""
    qf = lowpass(q, fs, cutoff)
    qdf = lowpass(q_dot, fs, cutoff) if q_dot is not None else np.gradient(qf, t, axis=0)
    return qf, qdf, np.gradient(qdf, t, axis=0)


def motion_bandwidth(q: np.ndarray, fs: float, share: float = BAND_POWER,
                     window: bool = False) -> float:
    """The frequency (Hz) under which ``share`` of the motion's power lies: q less its
    mean and linear trend, over every joint (the noise of an encoder or a sensor is
    white and weak, the motion strong and slow). ``window``: through a Hann window
    first, whose leakage falls off fast: a record that is not a whole number of the
    motion's periods, or a short one, otherwise spreads a slow motion's power far up
    (a 1.5 s piece of a 0.5 Hz multi-sine put 1 % of it past 30 Hz)."""
    n = len(q)
    x = np.arange(n) - (n - 1) / 2
    with np.errstate(all="ignore"):  # values near 1e308 overflow: reported as no band
        q = q - q.mean(axis=0)
        q = q - np.outer(x, (x @ q) / max(float(x @ x), 1e-300))
        if window:
            q = q * np.hanning(n)[:, None]
        power = np.sum(np.abs(np.fft.rfft(q, axis=0)) ** 2, axis=1)[1:]
    if not power.size or not np.isfinite(power.sum()) or power.sum() <= 0:
        return fs / 2
    k = int(np.searchsorted(np.cumsum(power) / power.sum(), share)) + 1
    return k * fs / n


def default_cutoff(q: np.ndarray, fs: float) -> float:
    """choices.CUTOFF_RULE: a cutoff tied to the sampling rate alone (100 Hz at 1 kHz)
    lets a 2^16-count encoder's steps, differentiated twice, swamp a slow motion's
    accelerations (docs/identify.md, "Choices, measured")."""
    return float(min(CUTOFF_SHARE * fs,
                     max(BAND_FACTOR * motion_bandwidth(q, fs), 50 * fs / len(q))))
