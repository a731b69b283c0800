"""Puts only where someone listens.

A put wakes Zenoh's sending thread and hands the GIL to whichever Python thread wants it:
on a busy machine 15-40 µs, against 3 µs in a tight loop, paid even when no subscriber
matches the key and Zenoh drops the sample. A simulation puts several such samples per
step (wheel ticks that only a same-container odometry reads, the clock's reports that a
windowed clock hears directly), so each publisher keeps, from Zenoh's matching listener,
whether anyone subscribes, and skips the put when nobody does.

The listener's word comes a moment after Zenoh's routing table has changed, a longer one
on a loaded machine, and a put in that moment to a sink just declared would be skipped
uncounted. So where the listener says nobody, the routing table itself is asked (1.8 µs,
no thread woken): a put is skipped only when Zenoh would route it nowhere.
"""

from __future__ import annotations

from typing import Any

import zenoh


class Audience:
    """Whether any subscriber matches a publisher's key, and a put that asks it first."""

    def __init__(self, publisher: zenoh.Publisher) -> None:
        self._publisher = publisher
        self._listener = publisher.declare_matching_listener(self._changed)
        # read after the listener is there, so a change in between is not missed
        self.heard = heard(publisher)

    def _changed(self, status: zenoh.MatchingStatus) -> None:
        self.heard = status.matching

    def put(self, payload: Any, **options: Any) -> None:
        if self.heard or heard(self._publisher):
            self._publisher.put(payload, **options)

    def undeclare(self) -> None:
        self._listener.undeclare()


def heard(publisher: zenoh.Publisher) -> bool:
    """Whether a subscriber matches the publisher's key now. (zenoh's stub types the
    status as a bool; it is a MatchingStatus.)"""
    status: Any = publisher.matching_status
    return bool(status.matching)
