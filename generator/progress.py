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

    def share(self, units: int, events: int) -> Share:
        """``units`` ticks spread over ``events`` calls of Share.advance (at most: the
        rest is ticked by Share.finish), for a step whose work comes in counted pieces."""
        return Share(self, units, events)


class Share:
    def __init__(self, progress: Progress, units: int, events: int):
        self.progress, self.units, self.events = progress, units, max(1, events)
        self.done = self.ticked = 0

    def advance(self) -> None:
        self.done += 1
        due = min(self.units, self.units * self.done // self.events)
        if due > self.ticked:
            self.progress.tick(due - self.ticked)
            self.ticked = due

    def finish(self) -> None:
        if self.ticked < self.units:
            self.progress.tick(self.units - self.ticked)
            self.ticked = self.units


SILENT = Progress()
