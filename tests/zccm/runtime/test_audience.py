"""A put goes out while someone listens, and is skipped, not queued, while nobody does."""

from __future__ import annotations

import zenoh

from tests.conftest import wait_for
from zccm.runtime.audience import Audience


def test_puts_reach_a_subscriber_that_comes_and_none_once_it_goes(
        sessions: tuple[zenoh.Session, zenoh.Session]) -> None:
    first, second = sessions
    publisher = first.declare_publisher("zccm/audience/x")
    audience = Audience(publisher)
    assert audience.heard is False
    audience.put(b"nobody hears this")  # skipped: nothing matches
    heard: list[bytes] = []
    subscriber = second.declare_subscriber("zccm/audience/**",
                                           lambda sample: heard.append(
                                               sample.payload.to_bytes()))
    wait_for(lambda: audience.heard)
    audience.put(b"one")
    wait_for(lambda: heard == [b"one"])
    subscriber.undeclare()
    wait_for(lambda: not audience.heard)
    audience.put(b"gone")
    local: list[bytes] = []
    again = first.declare_subscriber("zccm/audience/x",
                                     lambda sample: local.append(sample.payload.to_bytes()))
    wait_for(lambda: audience.heard)  # a subscriber of the same session counts too
    audience.put(b"two")
    wait_for(lambda: local == [b"two"])
    assert heard == [b"one"]
    again.undeclare()
    audience.undeclare()
    publisher.undeclare()


def test_a_put_before_the_listener_has_heard_still_reaches_a_routed_subscriber(
        sessions: tuple[zenoh.Session, zenoh.Session]) -> None:
    """The listener's word lags Zenoh's routing, most on a loaded machine; what counts is
    the routing: a sink that Zenoh already routes to gets the put."""
    first, second = sessions
    publisher = first.declare_publisher("zccm/audience/late")
    audience = Audience(publisher)
    heard: list[bytes] = []
    subscriber = second.declare_subscriber("zccm/audience/late",
                                           lambda sample: heard.append(
                                               sample.payload.to_bytes()))
    wait_for(lambda: publisher.matching_status.matching)
    audience.heard = False  # as if the listener's callback had not run yet
    audience.put(b"first")
    wait_for(lambda: heard == [b"first"])
    subscriber.undeclare()
    audience.undeclare()
    publisher.undeclare()
