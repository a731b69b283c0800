"""Events between instances of one container are handed over in order, each under its own
instance's lock, and counted as work in hand while they are."""

from __future__ import annotations

import threading
from typing import Any

from zccm.model.lifecycle import State
from zccm.runtime.handover import LocalSink, deliver_held, enlist, hand_over


class Host:
    def __init__(self, state: State = State.ACTIVE) -> None:
        self.state = state


class Counters:
    received = 0


class Busy:
    def __init__(self) -> None:
        self.level = self.most = 0

    def enter(self) -> None:
        self.level += 1
        self.most = max(self.most, self.level)

    def leave(self, received: int = 0) -> None:
        self.level -= 1


def sink(handler: Any, host: Host | None = None, dropped: list[str] | None = None,
         failed: list[str] | None = None, lock: threading.Lock | None = None) -> LocalSink:
    dropped = [] if dropped is None else dropped
    failed = [] if failed is None else failed
    return LocalSink("zccm/d/b/in", handler, lock or threading.Lock(), host or Host(),
                     Counters(), lambda key, why: dropped.append(why),
                     lambda exc, where: failed.append(f"{where}: {exc}"), lambda: None, "in")


def test_what_a_handler_pushes_on_is_handed_over_after_it_in_order() -> None:
    seen: list[str] = []
    later = sink(seen.append)

    def first(message: str) -> None:
        seen.append(message)
        hand_over([later], message + "'", None)  # pushed from inside a handler

    busy = Busy()
    hand_over([sink(first), later], "a", busy)
    assert seen == ["a", "a", "a'"]  # the second sink of "a" before what "a" pushed on
    assert busy.level == 0 and busy.most == 1


def test_a_thread_that_runs_steps_hands_over_when_its_step_ends() -> None:
    seen: list[str] = []
    target = sink(seen.append)

    def worker() -> None:
        enlist()
        hand_over([target], "held", None)
        seen.append("step ended")
        deliver_held()

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join(5)
    assert seen == ["step ended", "held"]


def test_a_sink_of_an_instance_not_live_drops_and_says_why() -> None:
    dropped: list[str] = []
    seen: list[str] = []
    hand_over([sink(seen.append, Host(State.PASSIVE), dropped)], "m", None)
    assert seen == [] and dropped == ["instance is passive"]


def test_a_handler_that_raises_is_reported_and_the_rest_goes_on() -> None:
    failed: list[str] = []
    seen: list[str] = []

    def broken(message: str) -> None:
        raise ValueError("bad")

    hand_over([sink(broken, failed=failed), sink(seen.append)], "m", None)
    assert failed == ["handler of sink 'in': bad"] and seen == ["m"]


def test_each_handler_runs_under_its_own_instances_lock() -> None:
    lock = threading.Lock()
    held: list[bool] = []
    hand_over([sink(lambda m: held.append(lock.locked()), lock=lock)], "m", None)
    assert held == [True] and not lock.locked()
