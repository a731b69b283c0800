"""The clock components read: wall time, or a deployment-wide simulated time.

Simulated time is published by one instance's container as ticks (``ClockTick``) at a fixed
step, paced at ``rate`` times wall speed. Every container follows the ticks it receives, so
timers and sleeps everywhere advance with the simulation, and slow down with it when the
machine cannot keep up, instead of racing ahead of it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class Clock:
    """Time as a component sees it; ``wait_until`` returns False when ``stop`` is set first."""

    def now(self) -> float:
        raise NotImplementedError

    def wait_until(self, deadline: float, stop: threading.Event) -> bool:
        raise NotImplementedError


class WallClock(Clock):
    """Seconds since the epoch, with waits that wake at once when stopped."""

    def now(self) -> float:
        return time.time()

    def wait_until(self, deadline: float, stop: threading.Event) -> bool:
        while True:
            remaining = deadline - time.time()
            if remaining <= 0:
                return not stop.is_set()
            if stop.wait(min(remaining, 0.5)):
                return False


class SimClock(Clock):
    """Simulated seconds, advanced by ticks; zero until the first tick arrives."""

    def __init__(self) -> None:
        self._t = 0.0
        self._changed = threading.Condition()

    def now(self) -> float:
        return self._t

    def advance(self, t: float) -> None:
        with self._changed:
            if t <= self._t:
                return
            self._t = t
            self._changed.notify_all()

    def wait_until(self, deadline: float, stop: threading.Event) -> bool:
        with self._changed:
            while self._t < deadline:
                if stop.is_set():
                    return False
                self._changed.wait(0.2)
        return not stop.is_set()

    def wake(self) -> None:
        """Let waiters re-check their stop flags now."""
        with self._changed:
            self._changed.notify_all()


class TickPacer:
    """Produces sim times step by step, paced at ``rate`` times wall speed.

    If the publisher falls behind by more than ``max_lag`` wall seconds, the schedule is
    reset rather than bursting to catch up: sim time slows down, it never jumps.
    """

    def __init__(self, step: float, rate: float, max_lag: float = 0.1) -> None:
        if step <= 0 or rate <= 0:
            raise ValueError("clock step and rate must be positive")
        self.step = step
        self.rate = rate
        self.max_lag = max_lag

    def run(self, publish: Callable[[float], None], stop: threading.Event) -> None:
        t = 0.0
        wall_origin = time.monotonic()
        sim_origin = 0.0
        while not stop.is_set():
            t += self.step
            due = wall_origin + (t - sim_origin) / self.rate
            delay = due - time.monotonic()
            if delay > 0:
                if stop.wait(delay):
                    return
            elif -delay > self.max_lag:
                wall_origin, sim_origin = time.monotonic(), t
            publish(t)
