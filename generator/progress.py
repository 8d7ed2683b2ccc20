"""Named steps of a long derivation, with their times, and ticks within them, for the
command line's progress bar and ``codegen -v``; silent when nobody listens."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager


class Progress:
    def __init__(self, on_step: Callable[[str, float], None] | None = None,
                 on_tick: Callable[[int], None] | None = None):
        self.on_step, self.on_tick = on_step, on_tick
        self.times: list[tuple[str, float]] = []

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        dt = time.perf_counter() - t0
        self.times.append((name, dt))
        if self.on_step:
            self.on_step(name, dt)

    def tick(self, count: int = 1) -> None:
        if self.on_tick:
            self.on_tick(count)


SILENT = Progress()
