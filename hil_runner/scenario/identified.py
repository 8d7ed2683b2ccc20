"""identified.yaml (written by ``hil-run identify``) as a scenario's initial a_d:
``estimates: {a_d: {file: identified.yaml}}``, the path relative to the scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..package import Package, RunnerError


def read_identified(path: Path, pkg: Package) -> np.ndarray:
    """a_d of an identified.yaml written for ``pkg`` (a RunnerError otherwise)."""
    from contract import located
    from contract.located import InputError

    try:
        data = located.load(Path(path), "identified parameters").data
    except InputError as exc:
        raise RunnerError("; ".join(exc.problems)) from None
    if not isinstance(data, dict) or not isinstance(data.get("a_d"), dict):
        raise RunnerError(f"{path}: not an identified.yaml (no a_d mapping): write one with "
                          "hil-run identify")
    if data.get("robot") != pkg.name or data.get("spec_sha256") != pkg.manifest["spec_sha256"]:
        raise RunnerError(f"{path} was identified for {data.get('robot')!r} of another spec, "
                          f"not this {pkg.name}: identify this arm")
    values = []
    for name in pkg.a_d_names:
        entry = data["a_d"].get(name)
        v = entry.get("value") if isinstance(entry, dict) else entry
        if not isinstance(v, int | float) or isinstance(v, bool) or not np.isfinite(v):
            raise RunnerError(f"{path}: a_d.{name}: no finite value")
        values.append(float(v))
    return np.array(values)
