"""The clock components read: wall time, or a deployment-wide simulated time.

Simulated time is published by one instance's container as ticks (``ClockTick``) at a fixed
step, paced at ``rate`` times wall speed. Every container follows the ticks it receives, so
timers and sleeps everywhere advance with the simulation, and slow down with it when the
machine cannot keep up, instead of racing ahead of it. Who publishes and follows the ticks,
and how the clock waits for the slowest instance, is zccm/lockstep.py.
"""

from __future__ import annotations

import threading
import time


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
