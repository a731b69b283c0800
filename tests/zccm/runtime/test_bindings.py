"""A port's bindings on one local session: a publisher's typed pushes reach a subscription in
order, on its own key and its sources', and what is not the sink's type is dropped, counted
and named."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import pytest
import zenoh

from tests.conftest import wait_for
from tests.plans.demo_components import Count, Listener, Other
from zccm.model.lifecycle import State
from zccm.runtime.bindings import DropLog, Publisher, Subscription
from zccm.runtime.counters import Counters
from zccm.wire import keys


def test_pushes_arrive_in_order_and_strangers_are_dropped(session: zenoh.Session) -> None:
    source, stray = keys.data("d", "talker", "count"), keys.data("d", "oddball", "other")
    sent, received = Counters(), Counters()
    drops = DropLog("listener", received)
    subscription = Subscription(session, "listener", Listener.count,  # type: ignore[arg-type]
                                [keys.data("d", "listener", "count"), source, stray],
                                received, drops, None)
    seen: list[int] = []
    host = SimpleNamespace(state=State.ACTIVE)
    subscription.start(lambda m: seen.append(m.n), threading.Lock(), host,
                       lambda exc, where: pytest.fail(f"{where}: {exc}"), lambda: None)
    talker = Publisher(session, source, Count, None, sent)
    oddball = Publisher(session, stray, Other, None, Counters())
    try:
        wait_for(lambda: talker.audience.heard and oddball.audience.heard)
        for n in range(200):
            talker.send(Count(n=n))
        oddball.send(Other(value=1.0))
        wait_for(lambda: len(seen) == 200 and received.dropped == 1)
        assert seen == list(range(200)) and sent.sent == 200
        assert received.received == 200
        assert drops.last.startswith(f"{stray}: message type") and "takes" in drops.last
        with pytest.raises(TypeError, match=r"carries \S*Count, got Other"):
            talker.send(Other(value=1.0))  # type: ignore[arg-type]
    finally:
        for binding in (talker, oddball, subscription):
            binding.undeclare()
