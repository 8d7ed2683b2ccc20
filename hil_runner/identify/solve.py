"""Least squares on the stacked inverse-dynamics regressor, tau = H(q, q_dot, q_ddot) a_d
(H = Y_d with q_dot_r = q_dot, q_ddot_r = q_ddot: docs/controllers.md, "Notation").

- OLS: a = argmin |H a - tau|^2; cov(a) = (H^T H)^-1 H^T S H (H^T H)^-1 with S each
  joint's residual variance.
- WLS: each joint's noise sigma_j from the residuals, rows weighted by 1/sigma_j, the
  weights re-estimated from the weighted fit's residuals (WLS_PASSES fits, starting
  from OLS's); cov(a) = (H^T S^-1 H)^-1 (the Gauss-Markov bound for that noise model).
- PC-WLS: the WLS fit over standard link parameters a rigid body can have (each link's
  pseudo-inertia positive semidefinite, friction >= 0): consistent.py.
- IV: instrumental variables (Janot, Vandanjon and Gautier 2014), for data whose q is
  noisy: the regressor of noisy, differentiated q is correlated with its own errors
  (and, in closed loop, with the torque's), which biases least squares towards zero; Z
  = H at a noise-free reference motion close to the measured one is not, so a =
  (Z^T W H)^-1 Z^T W tau is unbiased. W per joint from the IV residuals (iterated as
  WLS's). cov(a): where the residuals look like the torque's noise through the filter
  (their correlation between neighbouring samples the filter's), the sandwich
  A^-1 Z^T W R W Z A^-T as WLS's; otherwise the delete-a-block jackknife over
  JACKKNIFE_BLOCKS runs of consecutive samples: the regressor's errors are then
  differentiated noise, strongly anti-correlated from sample to sample, which the
  smooth instruments mostly average out, and the sandwich overstated the spread 26
  times on planar3 with 1 mrad on q (Newey-West 6 times, the jackknife 6 times too: an
  upper bound there).

A parameter that the data does not excite (a zero column, or a direction of H's null
space) is refused by name: its estimate would be any number.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contract import identified

from ..bind import Kernels
from ..package import Package, RunnerError
from .choices import METHODS
from .filters import lowpass
from .near_rest import MISFIT, at_rest, from_residuals, given_speeds, stepped_at_rest
from .samples import FullRate, Samples

WLS_PASSES = 3  # weights re-estimated from each fit's residuals at least this often...
REST_PASSES = 6  # _min_speeds: fits at most, each without the slow samples found so far
WLS_MAX, WLS_SETTLED = 40, 1e-4  # ...and on until no joint's noise moves by WLS_SETTLED
WEAK_INSTRUMENT = 0.3  # a reference this far (RMS, of a joint's motion) from q: IV refused
JACKKNIFE_BLOCKS = 20  # IV's covariance: blocks of consecutive samples left out in turn
UNEXCITED = 1e-8  # column-scaled singular values below this of the largest: no excitation
EXCITED = 1e-6  # a column's torque at the nominal value, relative to the measured torque
BOOT_BLOCKS, BOOT_DRAWS = 20, 400  # block_bootstrap's blocks and resampled fits
FULL_BYTES, FULL_CHUNK = 256 << 20, 16384  # parallel filtering's working set (_parallel)


@dataclass
class Identified:
    method: str
    names: list[str]
    values: np.ndarray
    std: np.ndarray
    condition: float
    residual_rms: np.ndarray  # per joint, N m
    samples: int
    # pc-wls: one physically consistent set of standard link parameters, by name
    standard: dict[str, float] | None = None
    # per parameter, the block bootstrap's deviation (block_bootstrap); None: IV
    boot: np.ndarray | None = None
    # near rest (near_rest.py): each joint's speed under which its samples were left
    # out, how many were, and how the speeds were set
    near_rest: tuple[np.ndarray, np.ndarray, str] | None = None

    def relative_error(self, truth: np.ndarray) -> np.ndarray:
        return np.abs(self.values - truth) / np.maximum(np.abs(truth), 1e-12)


def regressor(pkg: Package, s: Samples, build_dir: Path | None = None) -> np.ndarray:
    """H stacked: (count * n, p), one joint's row after another per sample; by parallel
    filtering where the samples were read so (data.FullRate), else at their states."""
    kernel = Kernels(pkg, build_dir)["regressor_id"]
    if not s.full:
        H = kernel(s.q, s.q_dot, s.q_ddot)
        return H.reshape(-1, H.shape[-1])
    return np.concatenate([_parallel(kernel, src, len(pkg.a_d_names)) for src in s.full])


def _parallel(kernel, src: FullRate, p: int) -> np.ndarray:
    """H at one source's kept samples by parallel filtering: H at every sample, each
    column through tau's filter, then the kept samples. At most FULL_BYTES of H at the
    full rate at a time: a column group over every sample, the kernel run on
    FULL_CHUNK samples at a time (a long 1 kHz log would otherwise hold gigabytes)."""
    rows, n = src.q.shape
    kept = np.arange(rows)[src.keep]
    out = np.empty((len(kept), n, p))
    group = int(max(1, min(p, FULL_BYTES // (8 * rows * n))))
    for c0 in range(0, p, group):
        cols = slice(c0, min(p, c0 + group))
        block = np.empty((rows, n, cols.stop - c0))
        for r0 in range(0, rows, FULL_CHUNK):
            r = slice(r0, min(rows, r0 + FULL_CHUNK))
            block[r] = kernel(src.q[r], src.q_dot[r], src.q_ddot[r])[:, :, cols]
        out[:, :, cols] = lowpass(block.reshape(rows, -1), src.fs, src.cutoff).reshape(
            block.shape)[kept]
    return out.reshape(-1, p)


def _excited(H: np.ndarray, tau: np.ndarray, names: list[str], nominal: np.ndarray
             ) -> float:
    """The column-scaled condition number; a RunnerError naming the parameters that the
    data leaves undetermined: a column whose torque at the spec's nominal value is under
    1e-6 of the measured torque's (a joint held still: its inertia columns are the
    filters' rounding, 1e-10, not zero), or a combination the data cannot separate."""
    p = H.shape[1]
    norms = np.linalg.norm(H, axis=0)
    scale = np.maximum(np.abs(nominal), 1e-3 * np.max(np.abs(nominal), initial=1.0))
    seen = norms * scale
    dead = [names[j] for j in range(p) if seen[j] <= EXCITED * np.linalg.norm(tau)]
    if dead:
        raise RunnerError(f"the data does not excite {', '.join(dead)} (their columns carry "
                          "no torque): move every joint, with accelerations and velocities "
                          "that vary")
    _, sv, vt = np.linalg.svd(H / norms, full_matrices=False)
    weak = sv < UNEXCITED * sv[0]
    if weak.any():
        null = np.abs(vt[weak]).max(axis=0)
        named = [names[j] for j in np.argsort(-null)[:6] if null[j] > 0.1]
        raise RunnerError(f"the data does not separate {', '.join(named)} (a combination of "
                          f"them is unexcited; condition {sv[0] / sv[-1]:.3g}): use a richer "
                          "motion")
    return float(sv[0] / sv[-1])


def identify(pkg: Package, s: Samples, method: str = "wls",
             build_dir: Path | None = None, min_speed: list[float] | None = None
             ) -> Identified:
    """a_d and its standard deviations from ``s`` by ``method`` (METHODS); each joint's
    samples slower than its ``min_speed`` (near_rest.min_speeds: one number, one per
    joint, or None for the default) left out of its rows."""
    try:
        with np.errstate(all="ignore"):
            return _identify(pkg, s, method, build_dir, min_speed)
    except np.linalg.LinAlgError as exc:
        raise RunnerError(f"the least-squares problem cannot be solved ({exc}): the data's "
                          "values are out of any arm's range, or it barely moves") from None


def _identify(pkg: Package, s: Samples, method: str, build_dir: Path | None,
              min_speed: list[float] | None) -> Identified:
    if method not in METHODS:
        raise RunnerError(f"--method {method!r}: choose one of {', '.join(METHODS)}")
    names = list(pkg.a_d_names)
    n, p = pkg.n, len(names)
    H = regressor(pkg, s, build_dir)
    tau = s.tau.reshape(-1)
    tau_all = tau
    v_min, why = _min_speeds(pkg, s, H, tau, min_speed, build_dir)
    rest = at_rest(s.q_dot, v_min).reshape(-1)
    kept = None
    if rest.any():  # those rows weigh nothing: every sum below skips them
        H, tau = H * ~rest[:, None], tau * ~rest
        kept = (~rest).reshape(-1, n).sum(axis=0)
    if not np.any(tau_all):
        raise RunnerError("the torque is zero in every sample: there is nothing to identify "
                          "from (a log of an arm that was not driven, or a torque column "
                          "left empty)")
    if len(tau) < p:
        raise RunnerError(f"{s.count} samples of {n} joints give {len(tau)} equations for "
                          f"{p} parameters: identification needs more samples")
    cond = _excited(H, tau, names, pkg.a_d_values)
    a, *_ = np.linalg.lstsq(H, tau, rcond=None)
    r = (tau - H @ a).reshape(-1, n)
    Hw, tw = H, tau
    if method == "ols":
        # each joint's own residual variance in the sandwich (H^T H)^-1 H^T S H
        # (H^T H)^-1: one variance pooled over joints put the deviations 0.5-3x off
        # per parameter where joints are unequally noisy
        sigma = np.tile(joint_sigma(r, s.count, p, n, kept), s.count)
        cov = _correlated_cov(H / sigma[:, None], s, n, H * sigma[:, None])
    elif method == "iv":
        a, cov, r = _instrumental(pkg, s, H, tau, build_dir)
    else:  # wls, and pc-wls's weights
        # each joint's noise from the residuals of the last fit, WLS_PASSES times: OLS's
        # residuals carry its misfit of the strong joints into the weak ones, whose rows
        # one pass then weighs far too little (docs/identify.md, "Choices, measured")
        a, Hw, tw, r = weighted_fit(H, tau, r, n, kept)
        cov = _correlated_cov(Hw, s, n)
    standard = None
    if method == "pc-wls":  # the WLS fit over physically consistent parameters only
        from .consistent import solve

        a, pi, pi_names = solve(pkg, Hw, tw)
        r = (tau - H @ a).reshape(-1, n)
        standard = dict(zip(pi_names, (float(v) for v in pi), strict=True))
    # the deviations are the unconstrained fit's (a bound where a constraint is active)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    boot = block_bootstrap(Hw, tw, s.count, n) if method != "iv" else None
    rows = (~rest).reshape(-1, n).sum(axis=0)
    rms = np.sqrt(np.sum(r ** 2, axis=0) / np.maximum(rows, 1))
    return Identified(method, names, a, std, cond, rms, s.count, standard, boot,
                      (v_min, s.count - rows, why))


def _min_speeds(pkg: Package, s: Samples, H: np.ndarray, tau: np.ndarray,
                min_speed: list[float] | None, build_dir: Path | None
                ) -> tuple[np.ndarray, str]:
    """Each joint's speed under which its samples are left out, and how it was set:
    given, or near_rest.from_residuals of a WLS fit to every sample."""
    n = pkg.n
    if min_speed:
        return given_speeds(n, list(min_speed)), "given (--min-speed)"
    sign = stepped_at_rest(pkg, build_dir)
    if not sign.any() or not np.any(tau):
        return np.zeros(n), "none: the package's friction is smooth at rest"
    # a fit biased by the slow samples spreads their misfit over every speed (a viscous
    # term that takes up the missing Coulomb's), so the speeds are found again from
    # each fit without them, its residuals taken on every sample, until they settle
    v = np.zeros(n)
    for _ in range(REST_PASSES):
        keep = ~at_rest(s.q_dot, v).reshape(-1)
        Hk, tk = H * keep[:, None], tau * keep
        rows = keep.reshape(-1, n).sum(axis=0)
        a, *_ = np.linalg.lstsq(Hk, tk, rcond=None)
        a, *_ = weighted_fit(Hk, tk, (tk - Hk @ a).reshape(-1, n), n, rows)
        new = from_residuals(s.q_dot, (tau - H @ a).reshape(-1, n), sign)
        if np.allclose(new, v, rtol=0.05, atol=0):
            break
        v = np.maximum(v, new)
    return v, (f"where a fit without them misfits the slowest samples {MISFIT:g}x over the "
               "rest, on joints whose friction has a sign(q_dot)")


def block_bootstrap(Hw: np.ndarray, tw: np.ndarray, count: int, n: int, seed: int = 0
                    ) -> np.ndarray:
    """Each parameter's standard deviation over fits to the samples' BOOT_BLOCKS runs
    of consecutive samples drawn with replacement (a block bootstrap over
    time): unlike the model-based deviations it does not assume that the model is
    right and the residuals are the sensor's noise, so a misfit correlated over time
    (friction the model lacks) widens it. Each block's normal equations once, each
    draw their weighted sum; NaN where too few draws could be solved."""
    blocks = np.array_split(np.arange(count), min(BOOT_BLOCKS, count))
    rows = [slice(b[0] * n, (b[-1] + 1) * n) for b in blocks]
    A = np.stack([Hw[r].T @ Hw[r] for r in rows])
    b = np.stack([Hw[r].T @ tw[r] for r in rows])
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(BOOT_DRAWS):
        weight = np.bincount(rng.integers(0, len(rows), len(rows)), minlength=len(rows))
        Aw = np.tensordot(weight, A, axes=1)
        if np.linalg.cond(Aw) > 1e14:
            continue  # a draw that lost a block's excitation
        draws.append(np.linalg.solve(Aw, np.tensordot(weight, b, axes=1)))
    if len(draws) < BOOT_DRAWS // 2:
        return np.full(Hw.shape[1], np.nan)
    return np.std(np.array(draws), axis=0, ddof=1)


def _correlated_cov(Hw: np.ndarray, s: Samples, n: int, Zw: np.ndarray | None = None
                    ) -> np.ndarray:
    """cov(a) of the least-squares fit to Hw (rows weighted to unit noise) where each
    joint's noise is correlated from one kept sample to the next as the filter makes it
    (s.correlation, per source; independent across joints and sources): the sandwich
    A^-1 B A^-T, A = Hw^T Hw, B = Hw^T R Hw with R the noise's correlation matrix, which
    is A itself for white noise. With instruments Zw, IV's: A = Zw^T Hw, B = Zw^T R Zw."""
    Zw = Hw if Zw is None else Zw
    A_inv = np.linalg.inv(Zw.T @ Hw)
    blocks = _noise_blocks(s)
    if Zw is Hw and all(len(rho) == 1 for _, rho in blocks):
        return A_inv
    B, row = np.zeros_like(A_inv), 0
    for count, rho in blocks:
        blk = Zw[row * n:(row + count) * n].reshape(count, n, -1)
        B += _toeplitz_form(blk, rho[:count])
        row += count
    return A_inv @ B @ A_inv.T


def _toeplitz_form(Z: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """sum over joints j and samples t, s of Z[t, j]^T rho_|t-s| Z[s, j]: Z^T (R Z) with
    R the noise's Toeplitz correlation along time, R Z each column convolved with the
    symmetric kernel (rho_K .. rho_1, rho_0, rho_1 .. rho_K). A lag at a time (Z^T of
    Z shifted, for each of rho's lags) took 160-233 s on a 1 kHz log kept whole
    (--decimate 1: thousands of lags); by FFT, a second."""
    if len(rho) == 1:
        flat = Z.reshape(-1, Z.shape[-1])
        return rho[0] * (flat.T @ flat)
    from scipy.signal import fftconvolve

    kernel = np.concatenate([rho[:0:-1], rho])[:, None, None]
    RZ = fftconvolve(Z, kernel, mode="same", axes=0)
    return np.einsum("tjp,tjq->pq", Z, RZ)


def _noise_blocks(s: Samples) -> list[tuple[int, np.ndarray]]:
    """Per source, its kept samples and the filtered noise's correlation between them;
    samples made by hand (no correlation given) are one source of white noise."""
    return s.correlation or [(s.count, np.ones(1))]


def _filtered_white(r: np.ndarray, s: Samples) -> bool:
    """Whether the residuals r (count, n; each joint's own scale) look like white noise
    through identify's filter: every source's and joint's correlation between
    neighbouring kept samples within 4 / sqrt(count) (four of its deviations for white
    noise) of the filter's rho_1. Differentiated noise of q is anti-correlated there
    (about -0.7 on planar3 with 1 mrad on q, where the filter leaves 0.1), a misfit of
    the model correlated near 1."""
    row = 0
    for count, rho in _noise_blocks(s):
        x = r[row:row + count] - r[row:row + count].mean(axis=0)
        row += count
        if count < 20:
            return False
        rho_1 = rho[1] if len(rho) > 1 else 0.0
        lag = np.sum(x[:-1] * x[1:], axis=0) / np.maximum(np.sum(x * x, axis=0), 1e-300)
        if np.any(np.abs(lag - rho_1) > 4 / math.sqrt(count)):
            return False
    return True


def weighted_fit(H: np.ndarray, tau: np.ndarray, r: np.ndarray, n: int,
                 kept: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Iterated WLS from the residuals r (count, n) of a first fit: each joint's noise
    from the last fit's residuals, at least WLS_PASSES times and until no joint's
    moves by WLS_SETTLED (three passes left the PUMA's wrist weighed 3-5x off at a 2 Hz
    cutoff, its held-out error 1.5 % where the settled weights give 0.3 %). a, the
    weighted H and tau, the residuals. ``kept``: as joint_sigma's."""
    count, p = len(r), H.shape[1]
    sigma = joint_sigma(r, count, p, n, kept)
    for k in range(WLS_MAX):
        w = np.tile(1.0 / sigma, count)
        Hw, tw = H * w[:, None], tau * w
        a, *_ = np.linalg.lstsq(Hw, tw, rcond=None)
        r = (tau - H @ a).reshape(-1, n)
        new = joint_sigma(r, count, p, n, kept)
        settled = np.max(np.abs(new - sigma) / sigma) < WLS_SETTLED
        sigma = new
        if k + 1 >= WLS_PASSES and settled:
            break
    return a, Hw, tw, r


def joint_sigma(r: np.ndarray, count: int, p: int, n: int,
                kept: np.ndarray | None = None) -> np.ndarray:
    """Each joint's noise from residuals r (count, n), p parameters shared by n joints;
    ``kept``: per joint, its rows in the fit where some were left out (near_rest)."""
    rows = count if kept is None else kept
    sigma = np.sqrt(np.sum(r ** 2, axis=0) / np.maximum(1, rows - p / n))
    return np.where(sigma > 0, sigma, max(float(sigma.max()), 1e-300))


def _instrumental(pkg: Package, s: Samples, H: np.ndarray, tau: np.ndarray,
                  build_dir: Path | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a, cov(a) and residuals by IV (module docstring), the joints' weights
    re-estimated from each fit's residuals WLS_PASSES times, from the unweighted fit's
    on, as WLS's are (one pass, as IV had, left the UR5's p6 at 2.4 times its bound,
    its spread over 300 noise draws; 1.05 as WLS with the passes)."""
    if s.reference is None:
        raise RunnerError("--method iv needs a reference motion (load_samples(..., "
                          "reference=True))")
    n, p = pkg.n, H.shape[1]
    Z = regressor(pkg, Samples(s.t, *s.reference, s.tau, s.sources), build_dir)
    # a reference far from the measured motion gives weak instruments, and IV's spread
    # then grows without bound (a redundant arm's run moves its null space its own way;
    # docs/identify.md, "Choices, measured"); measured in joint space, where q's own
    # noise is small
    moved = np.sqrt(np.mean((s.q - s.q.mean(axis=0)) ** 2, axis=0))
    apart = np.sqrt(np.mean((s.reference[0] - s.q) ** 2, axis=0)) / np.maximum(moved, 1e-12)
    far = [(pkg.joint_names[j], apart[j]) for j in range(n)
           if apart[j] > WEAK_INSTRUMENT]
    if far:
        raise RunnerError("the reference motion does not follow the measured one on joint "
                          + ", ".join(f"{nm} ({100 * v:.0f} % of its motion apart)"
                                      for nm, v in far)
                          + ": IV's instruments would be weak; use --method wls, or give a "
                          "reference closer to the motion (a CSV's q_ref columns)")
    w = np.ones(len(tau))
    for _ in range(1 + WLS_PASSES):
        Zw, Hw, tw = Z * w[:, None], H * w[:, None], tau * w
        A = Zw.T @ Hw
        # scaled by the columns' sizes: the PUMA's wrist columns are 1e-4 of the
        # shoulder's, which alone puts an unscaled A's condition past 1e12
        scale = np.outer(1.0 / np.maximum(np.linalg.norm(Zw, axis=0), 1e-300),
                         1.0 / np.maximum(np.linalg.norm(Hw, axis=0), 1e-300))
        if np.linalg.cond(A * scale) > 1e12:
            raise RunnerError("the reference motion's regressor does not determine the "
                              "parameters (Z^T H singular): use a reference that moves as "
                              "the data does")
        a = np.linalg.solve(A, Zw.T @ tw)
        r = (tau - H @ a).reshape(-1, n)
        w = np.tile(1.0 / joint_sigma(r, s.count, p, n), s.count)
    Zw, Hw, tw = Z * w[:, None], H * w[:, None], tau * w
    if _filtered_white(r, s):
        # residuals of the torque's noise alone: the sandwich under the filter's
        # correlation, as WLS's, which strays less from run to run than the jackknife
        # (docs/identify.md, "How good the standard deviations are")
        return a, _correlated_cov(Hw, s, n, Zw), r
    # otherwise (q's differentiated noise in the residuals, which cancels over the
    # record and a sandwich would count many times over), the jackknife: Z^T W H and
    # Z^T W tau per sample, summed per block, each of its fits the whole sum less one
    # block's
    blocks = np.array_split(np.arange(s.count), min(JACKKNIFE_BLOCKS, s.count))
    parts = [(Zw[rows].T @ Hw[rows], Zw[rows].T @ tw[rows])
             for rows in (slice(b[0] * n, (b[-1] + 1) * n) for b in blocks)]
    A_all, b_all = sum(P[0] for P in parts), sum(P[1] for P in parts)
    drops = np.array([np.linalg.solve(A_all - A, b_all - b) for A, b in parts])
    B = len(parts)
    dev = drops - drops.mean(axis=0)
    return a, (B - 1) / B * dev.T @ dev, r


def to_yaml(pkg: Package, result: Identified, sources: list[str], check=None,
            filtering: list[tuple[float, int, str]] | None = None,
            samples: Samples | None = None) -> str:
    """identified.yaml: every base parameter with its value, standard deviations and
    formula, the fit's condition and residuals, how each source was read and the cutoff
    chosen (from ``samples``), the validation; what a scenario's estimates read."""
    formulas = {e["name"]: e["formula"] for e in pkg.manifest["a_d"]}
    joints = [j["name"] for j in pkg.manifest["joints"]]
    lines = [f"# Base parameters of {pkg.name} identified by hil-run identify "
             f"({result.method.upper()}, {result.samples} samples)",
             *identified.header(pkg.name, pkg.manifest["spec_sha256"]),
             f"method: {result.method}", f"samples: {result.samples}",
             f"condition_number: {result.condition:.6g}   # column-scaled H",
             "residual_rms:     # N m (N for a prismatic joint), per joint",
             *[f"  {j}: {v:.6g}" for j, v in zip(joints, result.residual_rms, strict=True)],
             "sources:", *[f"  - {s!r}" for s in sources]]
    if filtering:
        lines += ["filtering:   # per source: the zero-phase cutoff, every k-th sample kept, "
                  "and the signals read (a run's sensors, its exact simulated state, a file)",
                  *[f"  - {{cutoff_hz: {fc:.6g}, decimate: {k}, signals: {read}}}"
                    for fc, k, read in filtering]]
    if samples is not None and samples.logs:
        lines.append("logs:   # per source: its sampling as found, and what was done")
        for rep in samples.logs:
            body = rep.yaml("    ")
            lines += ["  - " + body[0].lstrip(), *body[1:]]
    if samples is not None and samples.choice is not None:
        lines += ["cutoff:", *samples.choice.yaml(joints)]
    if result.near_rest is not None:
        v, left, why = result.near_rest
        lines += ["near_rest:   # each joint's samples slower than min_speed left out",
                  f"  how: {json.dumps(why)}",
                  "  min_speed: {" + ", ".join(f"{j}: {x:.6g}" for j, x in
                                               zip(joints, v, strict=True)) + "}",
                  "  left_out: {" + ", ".join(f"{j}: {int(k)}" for j, k in
                                              zip(joints, left, strict=True)) + "}"]
    if check is not None:  # validate.Prediction
        lines += ["validation:   # torque predicted on data not fitted",
                  "  sources:", *[f"    - {s!r}" for s in check.sources],
                  f"  scored_at_hz: {check.cutoff:.6g}   # the filter both sides go through",
                  "  rms_error:   # N m (N), per joint",
                  *[f"    {j}: {v:.6g}" for j, v in zip(joints, check.rms, strict=True)],
                  "  relative:    # of each joint's RMS torque",
                  *[f"    {j}: {v:.6g}" for j, v in zip(joints, check.relative, strict=True)]]
    lines.append("a_d:   # std: if the model is right; std_bootstrap: over time blocks")
    if result.standard:
        lines.insert(-1, f"{identified.STANDARD}:   # one physically consistent set (pc-wls), "
                         "link frames")
        for k, v in result.standard.items():
            lines.insert(-1, f"  {k}: {v!r}")
    boot = result.boot if result.boot is not None else [None] * len(result.names)
    for name, v, sd, b in zip(result.names, result.values, result.std, boot, strict=True):
        lines.append(f"  {name}: {identified.entry(v, sd, b)}   # {formulas[name]}")
    return "\n".join(lines) + "\n"
