"""Processes a run starts (the host firmware, QEMU, a sweep's workers) die with it, and
what a run that was killed left behind is cleaned by the next.

Linux delivers a child a signal of its choice when its parent dies
(``prctl(PR_SET_PDEATHSIG)``); a SIGKILL of hil-run then ends QEMU and the sweep's
workers too, where they ran on, reparented, for minutes. Elsewhere (no prctl) nothing
is set, as before.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _prctl():
    """libc's prctl, looked up here and not in the forked child (where a lock another
    thread held at the fork would never be released)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _prctl()


def die_with_parent(parent: int | None = None) -> None:
    """Ask the kernel to SIGKILL this process when its parent ends: a ``preexec_fn``
    for a child (``parent_watch()``), or the first call of a worker. ``parent``: the pid
    the parent had; where it already ended (between the fork and here, or while a
    worker was starting) this process ends at once, since the kernel's signal comes
    only for a death after the request."""
    if _PRCTL is not None:
        with contextlib.suppress(OSError):
            _PRCTL(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if parent is not None and os.getppid() != parent:
        os._exit(1)


def parent_watch():
    """A ``preexec_fn`` for subprocess.Popen: the child dies with this process."""
    return functools.partial(die_with_parent, os.getpid())


def alive(pid: int) -> bool:
    """Whether process ``pid`` exists (one of another user's counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's: alive
        return True
    return True


def temp_folder(prefix: str) -> tempfile.TemporaryDirectory:
    """A temporary folder named for this process (``<prefix><pid>-...``), after removing
    the ones of the same prefix whose process is gone (a run killed before its cleanup)."""
    root = Path(tempfile.gettempdir())
    for old in root.glob(f"{prefix}*-*"):
        pid = old.name[len(prefix):].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not alive(int(pid)):
            shutil.rmtree(old, ignore_errors=True)
    return tempfile.TemporaryDirectory(prefix=f"{prefix}{os.getpid()}-")
