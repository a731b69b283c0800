"""Lockstep: the deployment clock never runs more than ``lead`` sim seconds ahead of the
slowest instance, as Gazebo's lockstep does, so a loaded machine makes a run take longer
instead of coming out differently.

Three parts, one per place they run:
- ``Reach`` (each instance): how far the instance has got, from a mark sent through its work
  queue and, for each sink, the last instant its channel was empty.
- ``ClockFollower`` (each container of a plan with a simulated clock): follows the ticks,
  has each instance mark them, and publishes the lowest reach of its instances, in steps of
  ``lead / 4`` and at least every ``HEARTBEAT`` s; it also answers that figure when asked.
- ``ClockDriver`` (the container of the clock's source): learns who follows by asking, then
  paces the ticks with ``TickPacer``, waiting for the slowest through ``Followers``.

What is in flight between processes when the clock moves on is not seen, so under heavy load
a message can still be a few steps older than ``lead``.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

import zenoh

from . import keys, protocol
from .clock import SimClock
from .errors import DecodeError
from .plan import ClockEntry
from .protocol import ClockReached, ClockTick

log = logging.getLogger("zccm.lockstep")
HEARTBEAT = 0.2  # s of wall time between reports of a follower, at the most
PATIENCE = 12.0  # s a live follower that does not move is waited for: the default lease + 2


class Reach:
    """The sim time up to which one instance has handled its work queue and every sink."""

    def __init__(self, clock: SimClock, submit: Callable[..., None],
                 on_change: Callable[[], None]) -> None:
        self.clock = clock
        self.submit = submit
        self.on_change = on_change
        self._sinks: list[tuple[bool, float]] = []  # (busy, sim time it was last empty)
        self._marked = 0.0
        self._marking = False
        self._lock = threading.Lock()
        self.closed = False

    def add_sink(self) -> int:
        self._sinks.append((False, 0.0))
        return len(self._sinks) - 1

    def sink_empty(self, index: int) -> None:
        """The sink has handled all it was sent."""
        self._sinks[index] = (False, self.clock.now())
        self.on_change()

    def sink_busy(self, index: int) -> None:
        self._sinks[index] = (True, self._sinks[index][1])

    def follow(self, t: float) -> None:
        """Send a mark for tick t through the work queue, unless one is on its way."""
        with self._lock:
            if self._marking or self.closed:
                return
            self._marking = True
        self.submit(self._mark, t)

    def _mark(self, t: float) -> None:
        with self._lock:
            self._marked = t
            now = self.clock.now()
            self._marking = now > t
        if now > t:  # ticks came meanwhile: the next mark carries the newest
            self.submit(self._mark, now)
        self.on_change()

    def reached(self) -> float:
        """Right to within the event in hand: a pump woken a moment ago may still show empty."""
        busy = [since for working, since in self._sinks if working]
        return min([self._marked, *busy])


class ClockFollower:
    """A container's side of the clock: follow the ticks and say how far its instances are."""

    def __init__(self, session: zenoh.Session, deployment: str, node: str, spec: ClockEntry,
                 clock: SimClock, reaches: Callable[[], Iterable[Reach]]) -> None:
        self.spec = spec
        self.clock = clock
        self.reaches = reaches
        self._reported = self._reported_at = 0.0
        self._garbage = 0
        self._lock = threading.Lock()
        self.key = key = keys.clock_reached(deployment, f"{node}/{os.getpid()}")
        self._publisher = session.declare_publisher(key, encoding=protocol.encoding_of(
            ClockReached))
        self._entities: list[Any] = [
            self._publisher,
            session.declare_queryable(key, self._on_query),
            session.declare_subscriber(keys.clock(deployment), self._on_tick),
        ]

    @property
    def lockstep(self) -> bool:
        return self.spec.lead is not None

    def _on_tick(self, sample: zenoh.Sample) -> None:
        try:
            t = ClockTick.decode(sample.payload.to_bytes()).t
        except DecodeError as exc:
            self._garbage += 1
            if self._garbage == 1 or self._garbage % 1000 == 0:
                log.warning("clock: dropped a tick that does not decode (%d so far): %s",
                            self._garbage, exc)
            return
        self.clock.advance(t)
        if self.lockstep:
            for reach in list(self.reaches()):
                reach.follow(t)

    def reached(self) -> float:
        live = [r.reached() for r in list(self.reaches()) if not r.closed]
        return min(live, default=self.clock.now())

    def _on_query(self, query: zenoh.Query) -> None:
        protocol.answer(query, ClockReached(t=self.reached()), self.key)

    def report(self) -> None:
        """Publish the reach, but only on news: lead/4 further, or a heartbeat due."""
        assert self.spec.lead is not None
        reached = self.reached()
        with self._lock:
            wall = time.monotonic()
            if (reached < self._reported + self.spec.lead / 4
                    and wall - self._reported_at < HEARTBEAT):
                return
            self._reported, self._reported_at = reached, wall
        self._publisher.put(ClockReached(t=reached).encode()[0])

    def close(self) -> None:
        for entity in self._entities:
            entity.undeclare()


class ClockDriver:
    """The clock source's side: publish the ticks, in lockstep with the followers if led."""

    def __init__(self, session: zenoh.Session, deployment: str, spec: ClockEntry,
                 patience: float = PATIENCE) -> None:
        self.session = session
        self.deployment = deployment
        self.spec = spec
        self.patience = patience
        self.stop = threading.Event()
        self._entities: list[Any] = []
        self._thread: threading.Thread | None = None

    @property
    def started(self) -> bool:
        return self._thread is not None

    def start(self, followers: list[str] | None = None) -> None:
        """Start the ticks, waiting for ``followers`` (or for those that answer now)."""
        self._thread = threading.Thread(target=self._drive, args=(followers,), daemon=True,
                                        name="zccm-clock")
        self._thread.start()

    def _drive(self, expected: list[str] | None) -> None:
        followers = None
        if self.spec.lead is not None:
            followers = Followers(self.spec.lead, self.patience)
            for name in expected or []:
                followers.expect(name)
            strangers: set[str] = set()

            def container_gone(sample: zenoh.Sample) -> None:
                if sample.kind == zenoh.SampleKind.DELETE:
                    node, handle = keys.parse_container_alive(str(sample.key_expr))
                    followers.lost(f"{node}/{handle}")

            self._entities.append(self.session.liveliness().declare_subscriber(
                keys.container_alive(self.deployment), container_gone))

            def heard(sample: zenoh.Sample, answer: bool = False) -> None:
                name = keys.follower_of(str(sample.key_expr))
                try:
                    t = ClockReached.decode(sample.payload.to_bytes()).t
                except DecodeError:
                    t = None
                if answer and t is not None and expected is None:
                    followers.expect(name)
                if t is not None and followers.knows(name):
                    followers.report(name, t)
                elif name not in strangers:
                    strangers.add(name)
                    log.warning("clock: ignoring reports from %s (%s)", name,
                                "not a container of this launch" if t is not None
                                else "they do not decode")

            self._entities.append(self.session.declare_subscriber(
                keys.clock_reached(self.deployment), heard))
            for reply in self.session.get(keys.clock_reached(self.deployment), timeout=2.0):
                if reply.ok is not None:
                    heard(reply.ok, answer=True)
        publisher = self.session.declare_publisher(
            keys.clock(self.deployment), encoding=protocol.encoding_of(ClockTick),
            congestion_control=zenoh.CongestionControl.BLOCK)
        self._entities.append(publisher)
        rate = self.spec.rate

        def publish(t: float) -> None:
            publisher.put(ClockTick(t=t, rate=rate).encode()[0])

        TickPacer(self.spec.step, rate, followers=followers).run(publish, self.stop)

    def close(self) -> None:
        self.stop.set()
        for entity in self._entities:
            entity.undeclare()


class Followers:
    """The sim time each following container has reached, and a wait for the slowest.

    A follower is waited for while it lives: through a link outage shorter than the domain's
    lease, simulated time stands still. One whose container is gone (its liveliness ended: it
    exited, or its host was silent for the lease) or that does not move for ``patience`` wall
    seconds (a handler stuck for long) is no longer waited for, with a warning, until it
    reports again: the clock slows for the slowest, it never stops for good.
    """

    def __init__(self, lead: float, patience: float = PATIENCE) -> None:
        self.lead = lead
        self.patience = patience
        # follower -> (sim time reached, wall time it last moved on)
        self._reached: dict[str, tuple[float, float]] = {}
        self._ignored: set[str] = set()
        self._changed = threading.Condition()

    def expect(self, follower: str) -> None:
        with self._changed:
            self._reached.setdefault(follower, (0.0, time.monotonic()))

    def knows(self, follower: str) -> bool:
        return follower in self._reached

    def report(self, follower: str, t: float) -> None:
        """Reach only grows: a late answer from before cannot take a follower back, and a
        follower that only repeats where it is counts as not moving (a stuck handler)."""
        with self._changed:
            before = self._reached.get(follower, (-1.0, 0.0))[0]
            if t > before:
                self._reached[follower] = (t, time.monotonic())
            if follower in self._ignored and t > before:
                self._ignored.discard(follower)
                log.info("clock: %s reports again (at %.3f s)", follower, t)
            self._changed.notify_all()

    def lost(self, follower: str) -> None:
        with self._changed:
            if follower in self._reached and follower not in self._ignored:
                self._ignored.add(follower)
                log.warning("clock: going on without %s: its container is gone", follower)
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
