"""Big result buffers kept for the next batch once nothing refers to them.

A batch's fresh float64 result past glibc malloc's mmap threshold (32 MiB: a Panda's
(1e5, 7, 7) mass matrices are 39 MB) is mapped anew for every call and returned to
the kernel when freed, so every call pays its page faults (about 4 ms for 39 MB here,
a third of the batch's time). A Recycler keeps such buffers after their arrays are
gone and hands one out again for a result of the same size: the same memory, already
mapped. What it keeps is bounded (KEEP_BYTES of buffers nobody uses); ``release``
drops them.

A buffer is free when only the recycler refers to it: every array made from it (the
result, its views, views of those) holds it as its ``base``, so its reference count
says whether any is alive (CPython's counting; nothing is reused while one is).
"""

from __future__ import annotations

import math
import sys

import numpy as np

MIN_BYTES = 32 << 20  # below malloc's mmap threshold freed memory stays mapped anyway
KEEP_BYTES = 256 << 20  # free buffers kept at most
# references to a buffer in the loop below that are the recycler's own: its list's,
# the loop variable's and getrefcount's argument
_OWN = 3


class Recycler:
    def __init__(self) -> None:
        self._buffers: list[np.ndarray] = []  # most recently handed out last

    def empty(self, shape: tuple[int, ...]) -> np.ndarray:
        """An uninitialised float64 array of ``shape``, as np.empty's."""
        size = math.prod(shape)
        if size * 8 < MIN_BYTES:
            return np.empty(shape)
        bufs, buf = self._buffers, None
        for i in range(len(bufs)):  # (by index: an iterator's tuple would hold one)
            b = bufs[i]
            if b.size == size and sys.getrefcount(b) <= _OWN:
                buf = bufs.pop(i)
                break
        b = None
        if buf is None:
            buf = np.empty(size)
        bufs.append(buf)
        self._trim()
        return buf.reshape(shape)

    def _trim(self) -> None:
        """Drops the least recently used free buffers beyond KEEP_BYTES, and any bigger
        than that (one in use is only forgotten: it is freed with its last array)."""
        bufs, kept = self._buffers, 0
        for i in range(len(bufs) - 1, -1, -1):
            b = bufs[i]
            if b.nbytes > KEEP_BYTES:
                del bufs[i]
            elif sys.getrefcount(b) <= _OWN:
                kept += b.nbytes
                if kept > KEEP_BYTES:
                    del bufs[i]

    def release(self) -> None:
        """Forgets every buffer (those in use are freed with their last array)."""
        self._buffers.clear()

    @property
    def kept_bytes(self) -> int:
        """Bytes of the buffers kept that no array refers to."""
        bufs, kept = self._buffers, 0
        for i in range(len(bufs)):
            b = bufs[i]
            kept += b.nbytes if sys.getrefcount(b) <= _OWN else 0
        return kept
