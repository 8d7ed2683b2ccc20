"""Run folders (runs/NAME/): written atomically, never over something the user made.

A folder is replaced only when it is a run folder written by hil-run and the user said
``--force``; anything else is refused with a message that says what to do.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from contract.atomic import OutputError, may_write, write_dir

from ..package import RunnerError

MARKER = "hil-run"
WHAT = "a hil-run output folder"


def _is_run(directory: Path) -> bool:
    for name in ("summary.json", "compare.json", "sweep.json"):
        try:
            if json.loads((directory / name).read_text()).get("generator") == MARKER:
                return True
        except (OSError, ValueError, AttributeError):
            continue
    return False


MIN_FREE = 64 << 20  # bytes: a run folder (log, figures) of even a long run fits


def check_target(out: Path, force: bool, need: int = MIN_FREE) -> None:
    """Refuse early (before minutes of work) if ``out`` may not be written: not ours,
    an earlier run without --force, a folder we cannot write into, or a full disk."""
    out = Path(out)
    try:
        may_write(out, _is_run, WHAT)
    except OutputError as exc:
        raise RunnerError(str(exc)) from None
    if out.is_dir() and any(out.iterdir()) and not force:
        raise RunnerError(f"{out} holds an earlier run; pass --force to replace it, or choose "
                          "another --out")
    parent = out.parent.resolve()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise RunnerError(f"cannot write into {parent} (no permission): choose another --out")
    free = shutil.disk_usage(parent).free
    if free < need:
        raise RunnerError(f"only {free / 2**20:.0f} MiB free under {parent}, a run needs about "
                          f"{need / 2**20:.0f} MiB: free some space or choose another --out")


@contextlib.contextmanager
def signals_deferred() -> Iterator[list[int]]:
    """SIGINT and SIGTERM wait while a run folder is written (so none is left half
    written or hidden); the signals that came are listed for the caller to act on."""
    came: list[int] = []
    previous = {}

    def note(signum, frame):  # noqa: ARG001
        came.append(signum)

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, note)
        except ValueError:  # not the main thread: nothing to defer
            pass
    try:
        yield came
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def write_run(out: Path, force: bool, fill: Callable[[Path], None]) -> None:
    """``fill(tmp)`` writes every file into a temp dir, which then replaces ``out``
    (contract.atomic: a failed write puts the earlier run back)."""
    check_target(out, force, need=0)
    try:
        write_dir(out, fill, _is_run, WHAT)
    except OutputError as exc:
        raise RunnerError(str(exc)) from None
    except OSError as exc:
        # the disk filled or the folder went read-only during the run: the results go
        # to a fresh temp folder instead of being lost
        spare = Path(tempfile.mkdtemp(prefix=f"hil-run-{out.name}-"))
        try:
            fill(spare)
        except OSError:
            shutil.rmtree(spare, ignore_errors=True)
            raise RunnerError(f"cannot write {out} ({exc.strerror or exc}), nor a temp "
                              "folder: free some space and rerun") from None
        raise RunnerError(f"cannot write {out} ({exc.strerror or exc}); the run was written "
                          f"to {spare} instead") from None


def _finite(value):
    """JSON has no NaN or Infinity: a non-finite number is written as null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, np.generic):
        return _finite(value.item())
    return value


def save_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(_finite(data), indent=2, sort_keys=False, allow_nan=False)
                    + "\n")


SUMMARY_KEYS = {"generator": str, "controller": str, "mode": str, "precision": str,
                "robot": str, "scenario": str, "ts": (int, float), "task": list,
                "per_second": list, "average": dict, "faults": dict, "diverged": dict,
                "truth": dict}
LOG_FIELDS = ("t", "x", "x_d", "tau", "a_d_hat", "a_k_hat")


def load_run(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """A run folder's summary and log, checked: a damaged or foreign folder is a clear
    error naming the file, never a traceback later on."""
    path = Path(path)
    summary_file = path / "summary.json"
    if not summary_file.is_file():
        raise RunnerError(f"{path} is not a run folder (no summary.json): make one with "
                          "`hil-run sil ... --out` first")
    try:
        summary = json.loads(summary_file.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RunnerError(f"{summary_file}: damaged ({exc}); rerun the run") from None
    if not isinstance(summary, dict) or summary.get("generator") != MARKER:
        raise RunnerError(f"{summary_file}: not a hil-run summary; rerun the run")
    wrong = [k for k, kind in SUMMARY_KEYS.items() if not isinstance(summary.get(k), kind)]
    bad_rows = [i for i, r in enumerate(summary.get("per_second") or [])
                if not isinstance(r, dict) or not all(
                    isinstance(r.get(k), kind) for k, kind in
                    (("t", int), ("task_error", list), ("torque", list),
                     ("position_error", (int, float))))]
    if wrong or bad_rows:
        what = f"keys {', '.join(wrong)}" if wrong else f"per_second[{bad_rows[0]}]"
        raise RunnerError(f"{summary_file}: damaged or from another version ({what} missing "
                          "or of the wrong type); rerun the run")
    log_file = path / "log.npz"
    try:
        with np.load(log_file, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except Exception as exc:  # zipfile, EOF, pickle, format: all mean a damaged file
        raise RunnerError(f"{log_file}: damaged ({type(exc).__name__}: {exc}); rerun the "
                          "run") from None
    missing = [k for k in LOG_FIELDS if k not in arrays]
    rows = {len(arrays[k]) for k in LOG_FIELDS if k in arrays}
    if missing or len(rows) > 1 or any(arrays[k].dtype.kind not in "fiu"
                                       for k in LOG_FIELDS if k in arrays):
        what = ", ".join(missing) + " missing" if missing else "of unequal length or type"
        raise RunnerError(f"{log_file}: damaged (fields {what}); rerun the run")
    return summary, arrays
