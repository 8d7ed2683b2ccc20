"""IV's instruments: a noise-free motion close to the measured one. A run's is the
motion that tracks its scenario's x_d exactly (q_d itself for a Fourier trajectory on an
arm with as many joints as task coordinates; on a redundant arm, whose joints x_d does
not fix, the run's closed loop re-run in SIL with ideal sensors); a CSV's is its q_ref
columns (sources.py reads them)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..package import Package, RunnerError


def run_reference(path: Path, summary: dict, pkg: Package, times: np.ndarray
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
