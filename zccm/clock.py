"""The clock components read: wall time, or a deployment-wide simulated time.

Simulated time is published by one instance's container as ticks (``ClockTick``) at a fixed
step, paced at ``rate`` times wall speed. Every container follows the ticks it receives, so
timers and sleeps everywhere advance with the simulation, and slow down with it when the
machine cannot keep up, instead of racing ahead of it.

Each container also reports how far its instances have worked through the ticks, and the
pacer never runs more than ``lead`` simulated seconds ahead of the slowest (``Followers``):
a loaded machine makes a run take longer, not come out differently.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

log = logging.getLogger("zccm.clock")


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


class Followers:
    """The sim time each following container has worked through, and a wait for the slowest.

    A follower that makes no progress for ``patience`` wall seconds (a container that died,
    a handler stuck for long) is no longer waited for, with a warning, until it reports again:
    the clock slows for the slowest, it never stops for good.
    """

    def __init__(self, lead: float, patience: float = 5.0) -> None:
        self.lead = lead
        self.patience = patience
        self._reached: dict[str, tuple[float, float]] = {}  # follower -> (sim t, wall when)
        self._ignored: set[str] = set()
        self._changed = threading.Condition()

    def report(self, follower: str, t: float) -> None:
        """Progress only grows: a late answer from before cannot take a follower back."""
        with self._changed:
            before = self._reached.get(follower, (t, 0.0))[0]
            self._reached[follower] = (max(t, before), time.monotonic())
            if follower in self._ignored:
                self._ignored.discard(follower)
                log.info("clock: %s reports again (at %.3f s)", follower, t)
            self._changed.notify_all()

    def wait_for(self, t: float, stop: threading.Event) -> bool:
        """Block until every follower has reached ``t - lead``; True if that took a wait."""
        waited = False
        with self._changed:
            while not stop.is_set():
                now, due = time.monotonic(), t - self.lead - 1e-9
                late = {name: (reached, when) for name, (reached, when) in self._reached.items()
                        if reached < due and name not in self._ignored}
                if not late:
                    return waited
                for name, (reached, when) in late.items():
                    if now - when > self.patience:
                        self._ignored.add(name)
                        log.warning("clock: going on without %s: no progress for %g s (at"
                                    " %.3f s of %.3f s)", name, self.patience, reached, t)
                waited = True
                self._changed.wait(0.05)
        return waited


class TickPacer:
    """Produces sim times step by step, paced at ``rate`` times wall speed.

    If the publisher falls behind by more than ``max_lag`` wall seconds, or waits for its
    ``followers``, the schedule is reset rather than bursting to catch up: sim time slows
    down, it never jumps.
    """

    def __init__(self, step: float, rate: float, max_lag: float = 0.1,
                 followers: Followers | None = None) -> None:
        if step <= 0 or rate <= 0:
            raise ValueError("clock step and rate must be positive")
        self.step = step
        self.rate = rate
        self.max_lag = max_lag
        self.followers = followers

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
            if self.followers is not None and self.followers.wait_for(t, stop):
                wall_origin, sim_origin = time.monotonic(), t
            if stop.is_set():
                return
            publish(t)
