"""Fault injection for the tests and benchmarks: a transport wrapped so that whole
frames are damaged both ways, seeded (``hil-run pil --inject``)."""

from __future__ import annotations

import random
from collections import Counter

from . import protocol as wire


class FaultInjector:
    """Wraps a transport and damages whole frames both ways, with seeded randomness:
    drop, corrupt one octet, duplicate, reorder (replay the previous frame after this
    one), and bursts of random garbage. Every injected fault is counted."""

    def __init__(self, inner, drop=0.0, corrupt=0.0, duplicate=0.0, reorder=0.0,
                 garbage=0.0, seed=0):
        self.inner = inner
        self.p = {"drop": drop, "corrupt": corrupt, "duplicate": duplicate,
                  "reorder": reorder, "garbage": garbage}
        self.rng = random.Random(seed)
        self.injected: Counter = Counter()
        self.previous: bytes | None = None
        self.rx = wire.Deframer()

    def _hit(self, kind: str) -> bool:
        return self.p[kind] > 0 and self.rng.random() < self.p[kind]

    def _corrupt(self, frame: bytes) -> bytes:
        b = bytearray(frame)
        i = self.rng.randrange(len(b) - 1)  # keep the delimiter: damage, not desync
        b[i] ^= 1 << self.rng.randrange(8)
        return bytes(b)

    def write(self, data: bytes) -> None:
        out = b""
        if self._hit("garbage"):
            out += bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 64)))
            self.injected["tx_garbage"] += 1
        if self._hit("drop"):
            self.injected["tx_drop"] += 1
        else:
            frame = data
            if self._hit("corrupt"):
                frame = self._corrupt(frame)
                self.injected["tx_corrupt"] += 1
            out += frame
            if self._hit("duplicate"):
                out += frame
                self.injected["tx_duplicate"] += 1
            if self.previous is not None and self._hit("reorder"):
                out += self.previous  # an old frame arriving late
                self.injected["tx_reorder"] += 1
        self.previous = data
        self.inner.write(out)

    def read(self, timeout: float) -> bytes:
        data = self.inner.read(timeout)
        if not data:
            return data
        out = b""
        for chunk in self.rx.feed(data):
            frame = chunk + b"\x00"
            if self._hit("drop"):
                self.injected["rx_drop"] += 1
                continue
            if self._hit("corrupt"):
                frame = self._corrupt(frame)
                self.injected["rx_corrupt"] += 1
            out += frame
        return out

    def close(self) -> None:
        self.inner.close()
