"""All-or-nothing directory writes: a package or a run folder appears complete or not at all.

``write_dir`` fills a hidden temp folder beside the target and renames it into place;
an existing target is first renamed aside and put back if anything fails, so a failed
or interrupted write never leaves the old folder hidden, nor half a new one. Whether a
folder may be replaced at all is the caller's rule (``owned``): a folder the user made
is never touched.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path


class OutputError(Exception):
    """The target cannot be written; the message says why and what to do."""


def may_write(out: Path, owned: Callable[[Path], bool], what: str) -> None:
    """Refuse early (before minutes of work) if ``out`` is something we did not make."""
    out = Path(out)
    if not out.exists() and not out.is_symlink():
        return
    if out.is_dir() and not out.is_symlink() and (not any(out.iterdir()) or owned(out)):
        return
    raise OutputError(f"{out} exists and is not {what}; refusing to overwrite it: choose "
                      "another --out or move it away")


def cannot_write(parent: Path, exc: OSError) -> str:
    """Why ``parent`` (an output's folder) could not be made or written, and the fix: a
    file where a folder of the path should be is named as such ("File exists" said
    nothing of it)."""
    for p in (parent, *parent.parents):
        if p.exists() and not p.is_dir():
            return f"cannot write into {parent}: {p} is a file, not a folder; choose another --out"
    return f"cannot write into {parent}: {exc.strerror or exc}"


def write_dir(out: Path, fill: Callable[[Path], None], owned: Callable[[Path], bool],
              what: str) -> None:
    """``fill(tmp)`` writes every file into a temp folder, which then replaces ``out``."""
    out = Path(out)
    may_write(out, owned, what)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=out.parent))
    except OSError as exc:
        raise OutputError(cannot_write(out.parent, exc)) from None
    tmp.chmod(0o755)  # mkdtemp makes 0700; outputs are ordinary readable folders
    old: Path | None = None
    try:
        fill(tmp)
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            old.rmdir()
            os.rename(out, old)
        os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and old.exists() and not out.exists():
            os.rename(old, out)  # roll back: the earlier folder is where it was
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_files(out: Path, files: dict[str, bytes], owned: Callable[[Path], bool],
                what: str, carry: Sequence[str] = ()) -> None:
    """``write_dir`` for a set of files known in memory (relative path -> bytes);
    ``carry``: paths (files or folders) of the existing ``out`` copied into the new one,
    copied rather than moved, so that a failure leaves the old folder whole."""
    def fill(tmp: Path) -> None:
        for rel, data in sorted(files.items()):
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        for rel in carry:
            src, dst = Path(out) / rel, tmp / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            if src.is_dir() and not src.is_symlink():
                shutil.copytree(src, dst, symlinks=True)
            else:
                shutil.copy2(src, dst, follow_symlinks=False)

    write_dir(out, fill, owned, what)


def write_file(path: Path, text: str) -> None:
    """One text file, atomically: written beside ``path`` and renamed over it, so a
    reader never sees half of it. Whether ``path`` may be replaced is the caller's call;
    an OS error becomes an OutputError naming the file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
