"""The clock components read: wall time, or a deployment-wide simulated time.

Simulated time is published by one instance's container as ticks (``ClockTick``), paced at
``rate`` times wall speed or as fast as the instances go. Every container follows the ticks
it receives, so timers and sleeps everywhere advance with the simulation, and slow down with
it when the machine cannot keep up, instead of racing ahead of it. Who publishes and follows
the ticks, and how the clock waits for the slowest instance, is zccm/runtime/lockstep.py.
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from collections.abc import Callable
from typing import Protocol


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


class Busy(Protocol):
    """What a simulated clock tells about the work it wakes (the lockstep's Activity,
    zccm/runtime/lockstep.py)."""

    def enter(self) -> None: ...

    def leave(self, received: int = 0) -> None: ...


class SimClock(Clock):
    """Simulated seconds, advanced by ticks; zero until the first tick arrives.

    The clock knows what is due: the deadline of every thread waiting on it and of every
    callback set with ``call_at``, so the lockstep can jump to the next of them
    (``next_due``). With ``busy``, whatever a tick wakes is counted as work in hand from
    the moment the tick changes the time until it waits on the clock again, so a container
    never looks idle at a time whose work has not run yet.

    ``sleepers_last``: a tick runs the callbacks (timers) and leaves the threads that sleep
    until that instant asleep until ``wake_due``, which the exact lockstep calls once every
    event of the instant has been handled everywhere: a ``run()`` script that sleeps to t
    sees all that happened at t, never a part that raced it there.
    """

    def __init__(self, busy: Busy | None = None, sleepers_last: bool = False) -> None:
        self._t = 0.0
        self.busy = busy
        self.sleepers_last = sleepers_last
        self._changed = threading.Lock()
        # waiter -> (deadline, its event): a tick wakes only the threads it is due for
        self._waiting: dict[int, tuple[float, threading.Event]] = {}
        self._woken: set[int] = set()  # waiters a tick woke, counted busy for them
        self._calls: list[tuple[float, int, Callable[[], None]]] = []  # (deadline, id, fn)
        self._cancelled: set[int] = set()
        self._ids = itertools.count()
        self._counted = threading.local()  # whether this thread holds a busy count

    def now(self) -> float:
        return self._t

    def advance(self, t: float, inline: bool = False) -> None:
        """Move to t (never back), waking the waiters and running the callbacks due.
        ``inline``: the calling thread may run component code itself (``inline_here``): the
        clock's driver may, a Zenoh thread may not."""
        busy = self.busy
        if busy is not None:
            busy.enter()
        try:
            due: list[Callable[[], None]] = []
            with self._changed:
                if t <= self._t:
                    return
                # sleepers due before this tick wake now, if their instant's wake never came
                self._wake_until(self._t if self.sleepers_last else t)
                self._t = t
                while self._calls and self._calls[0][0] <= t:
                    _, call, fn = heapq.heappop(self._calls)
                    if call in self._cancelled:
                        self._cancelled.discard(call)
                    else:
                        due.append(fn)
            self._counted.inline = inline
            for fn in due:
                fn()
        finally:
            self._counted.inline = False
            if busy is not None:
                busy.leave()

    def _wake_until(self, t: float) -> None:
        """Under the lock: wake the sleepers due by t, each counted busy."""
        for waiter, (deadline, event) in list(self._waiting.items()):
            if deadline <= t:
                del self._waiting[waiter]
                self._woken.add(waiter)
                if self.busy is not None:
                    self.busy.enter()
                event.set()

    def sleepers_due(self) -> bool:
        """Whether a thread sleeps until an instant already reached, still to be woken."""
        t = self._t
        with self._changed:
            return any(deadline <= t for deadline, _ in self._waiting.values())

    def wake_due(self) -> None:
        """Wake the sleepers of the current instant (its events are all handled)."""
        busy = self.busy
        if busy is not None:
            busy.enter()
        try:
            with self._changed:
                self._wake_until(self._t)
        finally:
            if busy is not None:
                busy.leave()

    def inline_here(self) -> bool:
        """Whether a callback of ``call_at`` may run its work on the current thread."""
        return getattr(self._counted, "inline", False)

    def next_due(self) -> float:
        """The earliest deadline of a waiter or a callback still ahead; inf if none."""
        with self._changed:
            calls = [d for d, call, _ in self._calls if call not in self._cancelled]
            sleepers = [d for d, _ in self._waiting.values() if d > self._t]
            return min([*sleepers, *calls, float("inf")])

    def call_at(self, deadline: float, fn: Callable[[], None]) -> int:
        """Run fn on the thread of the tick that reaches ``deadline``; an id to cancel it."""
        call = next(self._ids)
        with self._changed:
            heapq.heappush(self._calls, (deadline, call, fn))
        return call

    def cancel(self, call: int) -> None:
        with self._changed:
            if any(c == call for _, c, _ in self._calls):
                self._cancelled.add(call)

    def wait_until(self, deadline: float, stop: threading.Event) -> bool:
        waiter, event = next(self._ids), threading.Event()
        with self._changed:
            if self._t >= deadline:
                return not stop.is_set()
            self._waiting[waiter] = (deadline, event)
        self.release_thread()  # waiting, this thread is no work in hand
        while True:
            with self._changed:  # woken is marked before the event is set
                if waiter in self._woken or stop.is_set():
                    self._waiting.pop(waiter, None)
                    if waiter in self._woken:
                        self._woken.discard(waiter)
                        self._counted.held = True
                    return not stop.is_set()
            event.wait(0.2)  # set when due, or by ``wake`` to look at ``stop``
            event.clear()

    def release_thread(self) -> None:
        """The calling thread is done with what a tick woke it for (it waits, or ends)."""
        if getattr(self._counted, "held", False):
            self._counted.held = False
            if self.busy is not None:
                self.busy.leave()

    def wake(self) -> None:
        """Let waiters look at their stop flags now."""
        with self._changed:
            events = [event for _, event in self._waiting.values()]
        for event in events:
            event.set()
