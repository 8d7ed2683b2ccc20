"""Validation of identified parameters: the torque they predict, H(q, q_dot, q_ddot) a,
on data that was not fitted, against the measured torque (per joint RMS, and a figure
of both over time with the error)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..package import Package
from .samples import Samples
from .solve import Identified, regressor


@dataclass
class Prediction:
    t: np.ndarray
    measured: np.ndarray  # (N, n), through the same filter as the fit's
    predicted: np.ndarray
    sources: list[str]
    cutoff: float = 0.0  # Hz: the filter measured and predicted torque both go through

    @property
    def rms(self) -> np.ndarray:
        return np.sqrt(np.mean((self.measured - self.predicted) ** 2, axis=0))

    @property
    def relative(self) -> np.ndarray:
        size = np.sqrt(np.mean(self.measured ** 2, axis=0))
        return self.rms / np.where(size > 0, size, 1.0)


def predicted(pkg: Package, s: Samples, result: Identified) -> Prediction:
    H = regressor(pkg, s)
    tau = (H @ result.values).reshape(-1, pkg.n)
    return Prediction(s.t, s.tau, tau, s.sources,
                      s.filtering[0][0] if s.filtering else 0.0)


def figure(pkg: Package, p: Prediction, path: Path) -> None:
    """One panel per joint: measured and predicted torque, and their difference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = pkg.n
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 0.8), sharex=True, squeeze=False)
    # several sources are stacked one after another: plot against the sample index's
    # time only where the record is one source
    x = p.t if len(p.sources) == 1 else np.arange(len(p.t))
    for i, (ax, joint) in enumerate(zip(axes[:, 0], pkg.manifest["joints"], strict=True)):
        ax.plot(x, p.measured[:, i], lw=1.0, label="measured")
        ax.plot(x, p.predicted[:, i], lw=1.0, ls="--", label="predicted")
        ax.plot(x, p.measured[:, i] - p.predicted[:, i], lw=0.8, color="0.4",
                label="error")
        ax.set_ylabel(f"{joint['name']}\n(N m)" if joint["type"] == "revolute"
                      else f"{joint['name']}\n(N)")
        ax.set_title(f"RMS error {p.rms[i]:.3g} ({100 * p.relative[i]:.2g} % of the RMS "
                     "torque)", fontsize=8, loc="right")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper left", fontsize=8, ncol=3)
    axes[-1, 0].set_xlabel("t (s)" if len(p.sources) == 1 else "sample")
    fig.suptitle(f"{pkg.name}: identified torque on data not fitted "
                 f"({', '.join(Path(s).name for s in p.sources)})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
