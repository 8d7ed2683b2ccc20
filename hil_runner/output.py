"""Run folders (runs/NAME/): written atomically, never over something the user made.

A folder is replaced only when it is a run folder written by hil-run and the user said
``--force``; anything else is refused with a message that says what to do.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from contract.atomic import OutputError, may_write, write_dir

from .package import RunnerError

MARKER = "hil-run"
WHAT = "a hil-run output folder"


def _is_run(directory: Path) -> bool:
    for name in ("summary.json", "compare.json"):
        try:
            if json.loads((directory / name).read_text()).get("generator") == MARKER:
                return True
        except (OSError, ValueError, AttributeError):
            continue
    return False


def check_target(out: Path, force: bool) -> None:
    """Refuse early (before minutes of work) if ``out`` may not be written."""
    try:
        may_write(out, _is_run, WHAT)
    except OutputError as exc:
        raise RunnerError(str(exc)) from None
    if out.is_dir() and any(out.iterdir()) and not force:
        raise RunnerError(f"{out} holds an earlier run; pass --force to replace it, or choose "
                          "another --out")


def write_run(out: Path, force: bool, fill: Callable[[Path], None]) -> None:
    """``fill(tmp)`` writes every file into a temp dir, which then replaces ``out``
    (contract.atomic: a failed write puts the earlier run back)."""
    check_target(out, force)
    try:
        write_dir(out, fill, _is_run, WHAT)
    except OutputError as exc:
        raise RunnerError(str(exc)) from None


def save_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n")


def load_run(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    summary_file = path / "summary.json"
    if not summary_file.is_file():
        raise RunnerError(f"{path} is not a run folder (no summary.json): make one with "
                          "`hil-run sil ... --out` first")
    try:
        summary = json.loads(summary_file.read_text())
        with np.load(path / "log.npz") as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise RunnerError(f"{path}: cannot read its summary.json/log.npz ({exc}); rerun it"
                          ) from exc
    return summary, arrays
