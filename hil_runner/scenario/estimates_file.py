"""identified.yaml (``hil-run identify``) and calibrated.yaml (``hil-run calibrate``) as
a scenario's initial estimates: ``estimates: {a_d: {file: identified.yaml}, a_k: {file:
calibrated.yaml}}``, the paths relative to the scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..package import Package, RunnerError


def read_identified(path: Path, pkg: Package, key: str = "a_d") -> np.ndarray:
    """``key`` (a_d of hil-run identify's file, a_k of hil-run calibrate's) of a file
    written for ``pkg`` (a RunnerError otherwise)."""
    from contract import identified, located
    from contract.located import InputError

    try:
        data = located.load(Path(path), "identified parameters").data
    except InputError as exc:
        raise RunnerError("; ".join(exc.problems)) from None
    tool = identified.WRITERS[key]
    if not isinstance(data, dict) or not isinstance(data.get(key), dict):
        raise RunnerError(f"{path}: no {key} mapping: write one with {tool}")
    if not identified.fitted_for(data, pkg.name, pkg.manifest["spec_sha256"]):
        raise RunnerError(f"{path} was identified for {data.get(identified.ROBOT)!r} of "
                          f"another spec, not this {pkg.name}: identify this arm")
    values = []
    for name in (pkg.a_d_names if key == "a_d" else pkg.a_k_names):
        v = identified.value(data[key].get(name))
        if v is None:
            raise RunnerError(f"{path}: {key}.{name}: no finite value")
        values.append(v)
    return np.array(values)
