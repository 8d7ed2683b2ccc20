"""Run folders (runs/NAME/): written atomically, never over something the user made.

Every folder hil-run writes holds a marker, ``.hil-run``, naming its kind (a run, a
sweep, a comparison) and every file hil-run put in it. A folder is replaced only when
the user said ``--force`` and its marker says it is of the same kind and holds nothing
else, and never when it is one of the command's inputs. While a command runs it holds a
lock beside its output folder (``.NAME.lock``, with its pid), so two runs given one
``--out`` cannot both write it; what a killed run left (a hidden ``.NAME.new-*`` folder,
or an earlier run moved aside) is cleaned up or put back by the next one, saying so.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from contract.atomic import OutputError, cannot_write, write_dir

from ..children import alive
from ..package import RunnerError
from .summary_schema import summary_problem

MARKER = "hil-run"
MARKER_FILE = ".hil-run"
KINDS = ("run", "sweep", "comparison")


def _marker(directory: Path) -> dict | None:
    try:
        data = json.loads((directory / MARKER_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("generator") != MARKER or \
            not isinstance(data.get("files"), list):
        return None
    return data


def _files(directory: Path) -> set[str]:
    return {str(p.relative_to(directory)) for p in directory.rglob("*")
            if not p.is_dir() and p.name != MARKER_FILE}


def why_not_replaceable(directory: Path, kind: str) -> str | None:
    """None when ``directory`` is a ``kind`` folder hil-run wrote and holds nothing
    else; otherwise why it may not be replaced."""
    marker = _marker(directory)
    if marker is None:
        return "was not written by hil-run (it has no .hil-run marker)"
    if marker.get("kind") != kind:
        return f"holds a {marker.get('kind')}, not a {kind}"
    foreign = sorted(_files(directory) - set(map(str, marker["files"])))
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        return f"holds files hil-run did not write ({shown})"
    return None


_LOCKS: dict[Path, Path] = {}
STALE_LOCK = 30.0  # s: a lock without a readable pid older than this was left by a crash


def release_locks() -> None:
    """Let go of every output this process holds (a command's end, and its exit)."""
    for lock in list(_LOCKS.values()):
        shutil.rmtree(lock, ignore_errors=True)
    _LOCKS.clear()


atexit.register(release_locks)


def lock(out: Path) -> None:
    """Hold ``out`` for this process (re-entrant); RunnerError naming the other process
    when another hil-run holds it."""
    out = Path(os.path.abspath(out))
    if out in _LOCKS:
        return
    path = out.parent / f".{out.name}.lock"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunnerError(cannot_write(out.parent, exc)) from None
    for _ in range(3):
        try:
            path.mkdir()
        except FileExistsError:
            try:
                pid = int((path / "pid").read_text())
            except (OSError, ValueError):
                pid = None
            age = time.time() - path.stat().st_mtime if path.exists() else 0.0
            if pid == os.getpid() or (pid is not None and not alive(pid)) or \
                    (pid is None and age > STALE_LOCK):
                shutil.rmtree(path, ignore_errors=True)  # ours from before, or stale
                continue
            raise RunnerError(f"{out} is being written by another hil-run"
                              + (f" (pid {pid})" if pid else "") + ": wait for it to end, "
                              "or choose another --out") from None
        except OSError as exc:
            raise RunnerError(cannot_write(out.parent, exc)) from None
        (path / "pid").write_text(str(os.getpid()))
        _LOCKS[out] = path
        _clean_leftovers(out)
        return
    raise RunnerError(f"cannot lock {out}: {path} keeps coming back; remove it and rerun")


def unlock(out: Path) -> None:
    path = _LOCKS.pop(Path(os.path.abspath(out)), None)
    if path is not None:
        shutil.rmtree(path, ignore_errors=True)


def _clean_leftovers(out: Path) -> None:
    """What a killed write left beside ``out`` (we hold its lock, so nobody else is
    writing it): hidden new folders are removed, an earlier run moved aside is put back
    when ``out`` itself is gone."""
    for tmp in sorted([*out.parent.glob(f".{out.name}.new-*"),
                       *out.parent.glob(f".{out.name}.runs-*")]):  # a sweep's kept runs
        shutil.rmtree(tmp, ignore_errors=True)
        print(f"hil-run: removed {tmp}, left by an interrupted write", file=sys.stderr)
    for old in sorted(out.parent.glob(f".{out.name}.old-*")):
        if not out.exists():
            os.rename(old, out)
            print(f"hil-run: put back {out}, moved aside by an interrupted write",
                  file=sys.stderr)
        else:
            shutil.rmtree(old, ignore_errors=True)
            print(f"hil-run: removed {old}, left by an interrupted write", file=sys.stderr)


MIN_FREE = 64 << 20  # bytes: a run folder (log, figures) of even a long run fits


def _same(a: Path, b: Path) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False


def check_target(out: Path, force: bool, need: int = MIN_FREE, kind: str = "run",
                 inputs: tuple[Path, ...] = ()) -> None:
    """Refuse early (before minutes of work) if ``out`` may not be written: one of the
    command's inputs, another process's output, not ours or of another kind, an
    earlier result without --force, a folder we cannot write into, or a full disk; and
    take its lock."""
    out = Path(out)
    for source in inputs:
        if _same(out, source):
            raise RunnerError(f"--out {out} is one of this command's inputs: choose another "
                              "--out (an input is never replaced)")
    lock(out)  # first: what a killed write left is cleaned up before out is judged
    if out.exists() or out.is_symlink():
        if not out.is_dir() or out.is_symlink():
            raise RunnerError(f"{out} exists and is not a folder hil-run wrote; refusing to "
                              "overwrite it: choose another --out or move it away")
        if any(out.iterdir()):
            why = why_not_replaceable(out, kind)
            if why is not None:
                raise RunnerError(f"{out} {why}; refusing to replace it: choose another "
                                  "--out or move it away")
            if not force:
                raise RunnerError(f"{out} holds an earlier {kind}; pass --force to replace "
                                  "it, or choose another --out")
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


def write_run(out: Path, force: bool, fill: Callable[[Path], None], kind: str = "run",
              inputs: tuple[Path, ...] = ()) -> None:
    """``fill(tmp)`` writes every file into a temp dir, which then replaces ``out``
    (contract.atomic: a failed write puts the earlier run back); the marker lists what
    was written."""
    check_target(out, force, need=0, kind=kind, inputs=inputs)

    def fill_marked(tmp: Path) -> None:
        fill(tmp)
        (tmp / MARKER_FILE).write_text(json.dumps(
            {"generator": MARKER, "kind": kind, "files": sorted(_files(tmp))}, indent=1)
            + "\n")

    try:
        write_dir(out, fill_marked, lambda d: why_not_replaceable(d, kind) is None,
                  f"a hil-run {kind} folder")
    except OutputError as exc:
        raise RunnerError(str(exc)) from None
    except OSError as exc:
        # the disk filled or the folder went read-only during the run: the results go
        # to a fresh temp folder instead of being lost
        spare = Path(tempfile.mkdtemp(prefix=f"hil-run-{out.name}-"))
        try:
            fill_marked(spare)
        except OSError:
            shutil.rmtree(spare, ignore_errors=True)
            raise RunnerError(f"cannot write {out} ({exc.strerror or exc}), nor a temp "
                              "folder: free some space and rerun") from None
        raise RunnerError(f"cannot write {out} ({exc.strerror or exc}); the run was written "
                          f"to {spare} instead") from None
    finally:
        unlock(out)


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


LOG_FIELDS = ("t", "q", "x", "x_d", "tau", "a_d_hat", "a_k_hat")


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
    wrong = summary_problem(summary)
    if wrong:
        raise RunnerError(f"{summary_file}: damaged or from another version (at {wrong}); "
                          "rerun the run")
    log_file = path / "log.npz"
    try:
        with np.load(log_file, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except Exception as exc:  # zipfile, EOF, pickle, format: all mean a damaged file
        raise RunnerError(f"{log_file}: damaged ({type(exc).__name__}: {exc}); rerun the "
                          "run") from None
    missing = [k for k in LOG_FIELDS if k not in arrays]
    if missing:
        raise RunnerError(f"{log_file}: damaged (fields {', '.join(missing)} missing); "
                          "rerun the run")
    wrong = _misshapen(arrays, summary)
    if wrong:
        raise RunnerError(f"{log_file}: damaged ({wrong}); rerun the run")
    return summary, arrays


# the columns of a run's log arrays, by what the summary says of the run: every
# reader indexes them so, and an array of other columns was an IndexError deep inside
JOINT_ARRAYS = ("q", "q_dot", "tau", "q_sensed", "q_dot_sensed", "tau_sensed")
TASK_ARRAYS = ("x", "x_dot", "x_d")


def _misshapen(arrays: dict[str, np.ndarray], summary: dict) -> str:
    """What is wrong with a log's arrays' types and shapes, or "": each real numbers;
    t a column of N times; every per-step array N rows (s, logged at its own rate,
    any); the joints' arrays one column a joint, the task's one a coordinate, the
    estimates one a parameter, flags one value a row."""
    odd = [k for k, v in arrays.items() if v.dtype.kind not in "fiu"]
    if odd:
        return f"{', '.join(odd)} not real numbers"
    t = arrays["t"]
    if t.ndim != 1:
        return f"t has shape {t.shape}, not one column of times"
    joints = summary.get("joint_types")
    n = len(joints) if isinstance(joints, list) else None  # older runs: any, one for all
    truth = summary["truth"]
    width = {**dict.fromkeys(JOINT_ARRAYS, n), **dict.fromkeys(TASK_ARRAYS,
                                                                len(summary["task"])),
             "a_d_hat": len(truth.get("a_d") or []) or None,
             "a_k_hat": len(truth.get("a_k") or []) or None}
    for k, v in arrays.items():
        if k in ("t", "s"):  # s is logged at its own rate
            continue
        if v.ndim == 0 or len(v) != len(t):
            return f"{k} has {len(v) if v.ndim else 'no'} rows where t has {len(t)}"
        if k == "flags" and v.ndim != 1:
            return f"flags has shape {v.shape}, not one value a row"
        if k in width and (v.ndim != 2 or width[k] not in (None, v.shape[1])):
            want = f"{width[k]} columns" if width[k] else "columns"
            return f"{k} has shape {v.shape}, not rows of {want}"
    ns = {v.shape[1] for k, v in arrays.items() if k in JOINT_ARRAYS}
    if len(ns) > 1:
        return f"the joints' arrays have {' and '.join(map(str, sorted(ns)))} columns"
    return ""


def drawn(folder: Path, draw: Callable[[], list[str]], record: dict) -> list[str]:
    """``draw()``'s figure names; where drawing fails (a plotting library's refusal, a
    full disk) a warning on stderr and in ``record["figure_error"]`` instead, and no
    half-drawn file left: the data a run or sweep computed is never lost to a figure."""
    before = set(folder.iterdir())
    try:
        return draw()
    except Exception as exc:  # noqa: BLE001 - any failure of a figure is only a warning
        for path in set(folder.iterdir()) - before:
            if path.suffix == ".png":
                path.unlink(missing_ok=True)
        record["figure_error"] = f"{type(exc).__name__}: {exc}"
        print(f"hil-run: warning: the figures could not be drawn ({record['figure_error']});"
              " the data is written: `hil-run compare` draws a run's figures from its "
              "folder", file=sys.stderr)
        return []
