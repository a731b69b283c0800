"""Events between instances of one container, handed over without Zenoh, in lockstep.

A connection whose source and sink live in the same container does not go through the
session: the message object itself is handed to the sink's handler on the thread that
pushed it, once that thread's step has ended and it holds no instance's lock (the worker
after its item, a pump after its wake, a facet's pump after its reply). A thread that runs
no steps (a ``run()`` script, a timer of the wall clock) hands over at once. Each handler
still runs under its own instance's lock, and a thread holds at most the one lock of the
handler it runs, so no two threads can wait for each other's lock. What a handler pushes
on is handed over in turn, in order, by the same loop.

Only under a lockstep clock, which waits for every sink anyway: on a wall clock, a slow sink
handed over would hold up its source (a camera would drop its frame rate for its detector)
and a latest-only sink would no longer skip a backlog, so there each sink keeps its pump.

The source still puts every message on Zenoh, for the sinks of other containers and for
recorders and viewers; the sink does not subscribe to that source's key, so nothing is
delivered twice. This saves a thread wake and a decode per event, which the lockstep clock
pays on every step of a simulation (docs/results.md, "Experiments as fast as the method").
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, Protocol

from zccm.errors import Stopped
from zccm.model.clock import Busy
from zccm.model.lifecycle import LIVE_STATES, State

_held = threading.local()


class Host(Protocol):
    state: State


class LocalSink:
    """One sink port of an instance, as the container's other instances deliver to it."""

    def __init__(self, key: str, handler: Callable[[Any], None], lock: threading.Lock,
                 host: Host, counters: Any, drop: Callable[[str, str], None],
                 fail: Callable[[BaseException, str], None], flush: Callable[[], None],
                 port: str) -> None:
        self.key, self.handler, self.lock, self.host = key, handler, lock, host
        self.counters, self.drop, self.fail, self.flush, self.port = (
            counters, drop, fail, flush, port)

    def take(self, message: Any) -> None:
        state = self.host.state
        if state is not State.ACTIVE and state not in LIVE_STATES:
            self.drop(self.key, f"instance is {state.value}")
            return
        with self.lock:
            self.counters.received += 1
            try:
                self.handler(message)
            except Stopped:
                pass
            except Exception as exc:
                self.fail(exc, f"handler of sink '{self.port}'")
        self.flush()


def enlist() -> None:
    """The calling thread runs steps: what it pushes is handed over when ``deliver_held``
    is called after each."""
    if getattr(_held, "queue", None) is None:
        _held.queue = []


def hand_over(sinks: list[LocalSink], message: Any, busy: Busy | None) -> None:
    queue = getattr(_held, "queue", None)
    if queue is not None:
        queue.append((sinks, message))
        return
    if busy is not None:
        busy.enter()
    _held.queue = [(sinks, message)]
    try:
        deliver_held()
    finally:
        del _held.queue
        if busy is not None:
            busy.leave()


def deliver_held() -> None:
    """Hand over what this thread's step pushed, and what that pushes on, in order."""
    queue = getattr(_held, "queue", None)
    while queue:
        sinks, message = queue.pop(0)
        for sink in sinks:
            sink.take(message)
