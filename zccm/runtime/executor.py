"""The executor of one instance: its work, one item at a time, under one lock.

The locking rule, which handlers, timers, facet operations, admin requests, lifecycle hooks
and ``run()`` scripts all follow: **whoever runs component code or changes the instance's
state holds the instance's lock.** The worker thread takes it for each queued item (timer
firings, admin requests, transitions, marks of the deployment clock); each sink's pump
thread takes it for each batch of events it delivers, and each facet operation's pump for
each call it serves (zccm/runtime/bindings.py). The one
exception is ``run()``, which runs on its own thread without the lock because it sleeps and
waits: what it does to the instance (``finish``, a failure) is queued to the worker, and it
takes ``Component.exclusive()`` itself to touch what handlers touch.

Timers on the wall clock run on threads of their own that only wait and queue a firing; on
a simulated clock the tick that reaches a timer's deadline queues its firing itself, with no
thread between (zccm/model/clock.py's ``call_at``). A firing still queued when the next is due is
counted as an overrun, not queued twice.

With a ``busy`` count (the lockstep's, zccm/runtime/lockstep.py), every queued item is work in hand
from its submission until it has run and its batches are put.
"""

from __future__ import annotations

import logging
import queue
import threading
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from zccm.errors import Stopped
from zccm.model.clock import Busy, Clock, SimClock
from zccm.runtime.handover import enlist

if TYPE_CHECKING:
    from zccm.model.component import Component
    from zccm.runtime.counters import Counters

log = logging.getLogger("zccm.executor")
OnError = Callable[[BaseException, str], None]


class Executor:
    """The worker of one instance: runs its queued items (timer firings, admin writes,
    transitions) one at a time under the instance's lock, and paces its periodic methods."""

    def __init__(self, name: str, lock: threading.Lock, clock: Clock, stop: threading.Event,
                 counters: Counters, on_error: OnError,
                 *, after_each: Callable[[], None] = lambda: None,
                 busy: Busy | None = None) -> None:
        """``after_each``: run after every item, out of the lock (the runtime puts the
        batches the item's pushes opened, zccm/runtime/batching.py)."""
        self.name = name
        self.busy = busy
        self.after_each = after_each
        self.lock = lock
        self.clock = clock
        self.stop = stop
        self.counters = counters
        self.on_error = on_error
        self._work: queue.SimpleQueue[tuple[Callable[..., Any], tuple[Any, ...]] | None] = (
            queue.SimpleQueue())
        self._worker = threading.Thread(target=self._serve, name=f"zccm-{name}", daemon=True)
        self._activity: list[threading.Thread] = []
        self._timers: list[list[int]] = []  # on a simulated clock: each timer's next call
        self._pending = 0  # items queued or running
        self._pending_lock = threading.Lock()

    def start(self) -> None:
        self._worker.start()

    # -- queued work ---------------------------------------------------------------------
    def submit(self, fn: Callable[..., Any], *args: Any) -> None:
        if self.busy is not None:
            self.busy.enter()
        with self._pending_lock:
            self._pending += 1
        self._work.put((fn, args))

    def run_soon(self, fn: Callable[[], None]) -> None:
        """A timer's firing: on the thread of the clock's driver, with nothing queued or
        running, at once (a thread wake less on every step of a simulation); else queued."""
        clock = self.clock
        if not (isinstance(clock, SimClock) and clock.inline_here() and self._pending == 0
                and self.lock.acquire(blocking=False)):
            self.submit(fn)
            return
        if self.busy is not None:
            self.busy.enter()
        enlist()
        try:
            fn()
        except Exception as exc:
            self.on_error(exc, getattr(fn, "__name__", str(fn)))
        finally:
            self.lock.release()
        self.after_each()
        if self.busy is not None:
            self.busy.leave()

    def call(self, fn: Callable[..., Any], *args: Any, timeout: float = 60.0) -> Any:
        """Run fn on the worker and wait for its result (or its exception)."""
        done = threading.Event()
        outcome: list[tuple[bool, Any]] = []

        def task() -> None:
            try:
                outcome.append((True, fn(*args)))
            except BaseException as exc:  # handed back to the caller's thread
                outcome.append((False, exc))
            done.set()

        self.submit(task)
        if not done.wait(timeout):
            raise TimeoutError(f"{self.name}: busy for more than {timeout:g} s")
        ok, value = outcome[0]
        if not ok:
            raise value
        return value

    def _serve(self) -> None:
        enlist()
        while (item := self._work.get()) is not None:
            fn, args = item
            try:
                with self.lock:
                    fn(*args)
            except Exception as exc:
                self.on_error(exc, getattr(fn, "__name__", str(fn)))
            self.after_each()
            with self._pending_lock:
                self._pending -= 1
            if self.busy is not None:
                self.busy.leave()
            # A held zenoh.Query is only finalised when the last reference goes.
            del item, fn, args

    def close(self) -> None:
        """End the worker once what is queued has run."""
        self._work.put(None)

    def join(self, timeout: float) -> None:
        if self._worker.is_alive() and self._worker is not threading.current_thread():
            self._worker.join(timeout)

    # -- timers and run() ----------------------------------------------------------------
    def start_activity(self, component: Component, is_active: Callable[[], bool]) -> None:
        """Start the component's timers and its ``run()`` script (after activation)."""
        self.stop.clear()
        for method, rate in type(component).__periodic__.items():
            if isinstance(self.clock, SimClock):
                self._schedule(self.clock, component, getattr(component, method), rate,
                               is_active)
                continue
            self._activity.append(threading.Thread(
                target=self._tick, args=(component, getattr(component, method), rate, is_active),
                name=f"zccm-{self.name}-{method}", daemon=True))
        run = getattr(component, "run", None)
        if callable(run):
            self._activity.append(threading.Thread(target=self._run_script, args=(run,),
                                                   name=f"zccm-{self.name}-run", daemon=True))
        for thread in self._activity:
            thread.start()

    def stop_activity(self) -> None:
        """Stop timers and ``run()``: they see ``stop`` at their next wait."""
        self.stop.set()
        if isinstance(self.clock, SimClock):
            for timer in self._timers:
                self.clock.cancel(timer[0])
            self._timers = []
            self.clock.wake()
        current = threading.current_thread()
        for thread in self._activity:
            if thread is not current:
                thread.join(timeout=5.0)
        self._activity = []

    def _tick(self, component: Component, method: Callable[[], None], rate: float | str,
              is_active: Callable[[], bool]) -> None:
        pending = threading.Event()
        stop = self.stop

        def fire() -> None:  # a finished instance's work is done: its timers stop
            pending.clear()
            if is_active() and not stop.is_set():
                method()

        fire.__name__ = f"timer {method.__name__}()"
        deadline = self.clock.now() + _period(component, rate)
        while self.clock.wait_until(deadline, stop):
            if pending.is_set():
                self.counters.overruns += 1
            else:
                pending.set()
                self.submit(fire)
            deadline = _next_deadline(deadline, _period(component, rate), self.clock.now())

    def _schedule(self, clock: SimClock, component: Component, method: Callable[[], None],
                  rate: float | str, is_active: Callable[[], bool]) -> None:
        """A timer as callbacks of the simulated clock, each setting the next."""
        pending = threading.Event()
        stop, timer = self.stop, [-1]
        deadline = clock.now() + _period(component, rate)

        def fire() -> None:  # a finished instance's work is done: its timers stop
            pending.clear()
            if is_active() and not stop.is_set():
                method()

        fire.__name__ = f"timer {method.__name__}()"

        def due() -> None:
            nonlocal deadline
            while not stop.is_set():
                if pending.is_set():
                    self.counters.overruns += 1
                else:
                    pending.set()
                    self.run_soon(fire)
                now = clock.now()
                deadline = _next_deadline(deadline, _period(component, rate), now)
                if deadline > now:
                    timer[0] = clock.call_at(deadline, due)
                    return

        timer[0] = clock.call_at(deadline, due)
        self._timers.append(timer)

    def _run_script(self, run: Callable[[], None]) -> None:
        try:
            run()
        except Stopped:
            pass
        except Exception as exc:
            self.submit(self.on_error, exc, "run()")
        finally:
            release = getattr(self.clock, "release_thread", None)
            if release is not None:
                release()


def _next_deadline(deadline: float, period: float, now: float) -> float:
    """One period on; a timer more than a period behind goes on from now instead of
    firing the periods it missed."""
    deadline += period
    return now + period if deadline < now - period else deadline


def _period(component: Component, rate: float | str) -> float:
    """A rate named by an attribute is read again each period, so `config set` applies."""
    hz = float(getattr(component.attributes, rate)) if isinstance(rate, str) else rate
    return 1.0 / hz if hz > 0 else 1.0


def format_failure(exc: BaseException) -> str:
    """The traceback of a component's own exception: a bug to fix, so it is shown whole."""
    return "".join(traceback.format_exception(exc)).rstrip()
