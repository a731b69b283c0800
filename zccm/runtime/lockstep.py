"""Lockstep: the deployment clock moves on only as far as its slowest container lets it, so
a loaded machine makes a run take longer instead of coming out differently.

Two ways, by the plan's ``clock.lead``:
- **windowed** (``lead: L``, 0.05 s by default): the clock may run L simulated seconds ahead
  of the slowest container, so ticks overlap the round trips, at the price of messages up
  to L late (and, under heavy load, what is in flight a few steps more). Results vary run
  to run within that window.
- **exact** (``lead: 0``): the clock goes from t to the next instant anything is due (a
  timer, a sleep; at least one step) only once every container is idle at t and has taken
  every message the others sent it. No instance ever sees a message later, in simulated
  time, than the instant it was sent, whatever the load, and a run is the same to the digit
  at any rate; it pays a round trip per instant, about twice the windowed clock's time.

Three parts, one per place they run:
- ``Activity`` (each container): its work in hand, counted as items are queued, samples
  taken and ticks wake timers and sleeps, and the deliveries it sent and took.
- ``ClockFollower`` (each container): follows the ticks and reports, whenever it goes idle
  with news, its time, whether it is idle, what is due next and its deliveries.
- ``ClockDriver`` (the container of the clock's source): learns who follows by asking, then
  paces the ticks with ``TickPacer``, waiting for the followers through ``Followers``, and
  for a launcher of the run through ``LauncherWatch``.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import zenoh

from zccm.deploy.entries import ClockEntry
from zccm.errors import DecodeError
from zccm.model.clock import SimClock
from zccm.runtime.audience import Audience
from zccm.wire import keys, protocol
from zccm.wire.protocol import ClockReached, ClockTick

log = logging.getLogger("zccm.lockstep")
HEARTBEAT = 0.2  # s of wall time between reports of a windowed follower, at the most
# s of wall time an exact follower holds back news for the others to catch up (see report)
HOLD = 0.2
PATIENCE = 12.0  # s a live follower that does not move is waited for: the default lease + 2
# s of wall time a clock waits, every follower idle, for deliveries it was told were sent
# before it counts them lost (a sink whose instance went away, a sample Zenoh dropped)
SETTLE = 2.0
# after a follower is given up, the others are given this many times the patience: a peer
# lost mid-run holds up, for several leases, the Zenoh sessions that were sending to it
# (eclipse-zenoh/zenoh#1876), and the survivors must not be given up for that
RIDE_OUT = 6


class Sender(Protocol):
    def deliveries(self) -> dict[str, int]: ...


class Activity:
    """The work in hand in one container, and the deliveries it sent and took.

    ``busy`` counts what is under way: items queued on an executor, samples a pump has taken
    and not yet handled, calls being served, and what a tick woke until it waits again.
    ``on_idle`` runs each time it falls to zero. Deliveries sent are counted by the node of
    the sink they go to, so a container can tell when it has taken all it was sent.
    """

    def __init__(self, clock: SimClock) -> None:
        self.clock = clock
        self.busy = 0
        self.received = 0
        self.since = 0.0  # sim time the container last went busy
        self.on_idle: Callable[[], None] = lambda: None
        self._senders: list[Sender] = []
        self._retired: dict[str, int] = {}  # deliveries of senders since closed
        self._lock = threading.Lock()
        self._acquire, self._release = self._lock.acquire, self._lock.release

    def enter(self) -> None:
        self._acquire()
        if self.busy == 0:
            self.since = self.clock.now()
        self.busy += 1
        self._release()

    def leave(self, received: int = 0) -> None:
        self._acquire()
        self.busy -= 1
        self.received += received
        idle = self.busy == 0
        self._release()
        if idle:
            self.on_idle()

    def add_sender(self, sender: Sender) -> None:
        with self._lock:
            self._senders.append(sender)

    def retire_sender(self, sender: Sender) -> None:
        with self._lock:
            if sender in self._senders:
                self._senders.remove(sender)
                _add(self._retired, sender.deliveries())

    def standing(self) -> tuple[float, bool, float]:
        """(time, idle, sim time it went busy): all a windowed clock waits on."""
        with self._lock:
            return self.clock.now(), self.busy == 0, self.since

    def snapshot(self) -> tuple[float, bool, float, dict[str, int], int]:
        """(time, idle, sim time it went busy, deliveries sent by node, taken), read
        together: the time cannot move while idle is read, since a tick counts as work."""
        with self._lock:
            t, idle, since, received = self.clock.now(), self.busy == 0, self.since, self.received
            sent = dict(self._retired)
            for sender in self._senders:
                _add(sent, sender.deliveries())
        return t, idle, since, sent, received


def _add(total: dict[str, int], more: dict[str, int]) -> None:
    for node, count in more.items():
        total[node] = total.get(node, 0) + count


def node_of(follower: str) -> str:
    return follower.rpartition("/")[0]


def missing(reports: dict[str, ClockReached], sinks: set[str] | None = None) -> int:
    """Deliveries the followers say they sent and the containers of their nodes have not
    said they took (0 if all are taken; a lagging report can make it negative), counting
    only those sent to the nodes ``sinks`` if given."""
    expected: dict[str, int] = {}
    taken: dict[str, int] = {}
    for name, r in reports.items():
        _add(expected, r.sent)
        node = node_of(name)
        taken[node] = taken.get(node, 0) + r.received
    nodes = {*expected, *taken} if sinks is None else sinks
    gaps = [expected.get(n, 0) - taken.get(n, 0) for n in nodes]
    return sum(gaps) if any(gaps) else 0


def quiet(reports: dict[str, ClockReached], t: float) -> bool:
    """Whether the instant t is done everywhere: every follower idle at t, and each node's
    containers have taken all the others sent them."""
    return all(r.idle and r.t >= t for r in reports.values()) and missing(reports) == 0


class ClockFollower:
    """A container's side of the clock: follow the ticks and say where its instances are.

    Exact, it hears every follower's reports, and so knows when the instant is done
    everywhere: then it wakes its own sleepers itself, without a word from the driver
    (which sends one all the same if a container still has sleepers due, ``wake``). It
    reports only when it is idle having taken all it was sent, or when asked.
    ``local``: the driver of this container, which takes its reports directly as well.
    """

    def __init__(self, session: zenoh.Session, deployment: str, node: str, spec: ClockEntry,
                 clock: SimClock, activity: Activity | None) -> None:
        self.spec = spec
        self.clock = clock
        self.activity = activity
        self.local: Callable[[str, ClockReached | None], None] | None = None
        self._reported: tuple[Any, ...] = ()
        self._reported_at = 0.0
        self._reach = 0.0  # windowed: the reach last reported
        self._count = 0
        self._garbage = 0
        self._lock = threading.Lock()
        self.name = f"{node}/{os.getpid()}"
        self.node = node
        self._others: dict[str, ClockReached] = {}  # exact: the other followers' last word
        self._held: threading.Timer | None = None  # exact: the news held back, to send
        self.listed: list[str] = []  # the followers the driver waits for, from its ticks
        self.key = key = keys.clock_reached(deployment, self.name)
        self._publisher = session.declare_publisher(key, encoding=protocol.encoding_of(
            ClockReached))
        self._audience = Audience(self._publisher)
        self._entities: list[Any] = [
            self._audience,
            self._publisher,
            session.declare_queryable(key, self._on_query),
            session.declare_subscriber(keys.clock(deployment), self._on_tick),
        ]
        if spec.lead == 0:
            self._entities.append(session.declare_subscriber(
                keys.clock_reached(deployment), self._on_report))
        if activity is not None:
            activity.on_idle = self.report

    def _on_tick(self, sample: zenoh.Sample) -> None:
        try:
            tick = ClockTick.decode(sample.payload.to_bytes())
        except DecodeError as exc:
            self._garbage += 1
            if self._garbage == 1 or self._garbage % 1000 == 0:
                log.warning("clock: dropped a tick that does not decode (%d so far): %s",
                            self._garbage, exc)
            return
        if tick.followers is not None:
            self.listed = tick.followers
        if tick.wake:
            self.wake(tick.t)
        else:
            self.advance(tick.t)

    def _on_report(self, sample: zenoh.Sample) -> None:
        """Another follower's report; this container's driver (``local``) hears it too, so
        a process decodes each report once."""
        name = keys.follower_of(str(sample.key_expr))
        if name == self.name:
            return
        try:
            reached: ClockReached | None = ClockReached.decode(sample.payload.to_bytes())
        except DecodeError:
            reached = None
        if self.local is not None:
            self.local(name, reached)
        if reached is None:
            return
        with self._lock:
            before = self._others.get(name)
            if before is not None and reached.n and reached.n <= before.n:
                return
            self._others[name] = reached
        self.report()

    def wake(self, t: float) -> None:
        """The instant t is done everywhere: wake the sleepers due by then."""
        if self.clock.now() == t:
            self.clock.wake_due()

    def advance(self, t: float, inline: bool = False) -> None:
        """Move to t; an idle container says so at once, a busy one when it goes idle.
        ``inline``: called by this container's driver, whose thread may run the timers."""
        self.clock.advance(t, inline)
        if self.spec.lead:
            self.report()

    def reached(self) -> ClockReached:
        if self.activity is None:
            return ClockReached(t=self.clock.now())
        t, idle, since, sent, received = self.activity.snapshot()
        due = self.clock.next_due()
        with self._lock:
            self._count += 1
            count = self._count
        return ClockReached(t=t, idle=idle, since=since, sent=sent, received=received,
                            next=due if math.isfinite(due) else None,
                            waking=self.clock.sleepers_due(), n=count)

    def _on_query(self, query: zenoh.Query) -> None:
        protocol.answer(query, self.reached(), key=self.key)

    def report(self, held: bool = False) -> None:
        """Say where the container is, but only on news: windowed, at most every lead/4 of
        sim time or a heartbeat. Exact: the first time it is idle at an instant, then only
        once it has taken all that the others, having reported at that instant, say they
        sent it (what the driver waits for), or after ``HOLD`` all the same: a follower
        that never reports again (its host cut off) must not hold back the others' word, or
        the driver would take them all for stuck. And not while the instant is done
        everywhere and its own sleepers are still to wake (it wakes them, says so after)."""
        lead = self.spec.lead
        if lead is None:
            return
        if lead > 0:
            self._report_windowed(lead)
            return
        now = self.reached()
        if lead == 0 and now.idle and not held:
            with self._lock:
                reports = {**self._others, self.name: now}
                listed = self.listed
                first = not self._reported or self._reported[0] < now.t
            if listed and all(name in reports for name in listed):
                reports = {name: reports[name] for name in listed}
                if now.waking and quiet(reports, now.t):
                    self.clock.wake_due()  # its end calls report again
                    return
                if not first and not (all(r.t >= now.t for r in reports.values())
                                      and _taken_all(reports, self.name)):
                    self._hold()
                    return
        news = (now.t, now.idle, now.sent, now.received, now.next, now.waking)
        with self._lock:
            if news == self._reported:
                return
            self._reported = news
        self._send(now)

    def _hold(self) -> None:
        """Send what is held back in ``HOLD``, unless news goes out before."""
        with self._lock:
            if self._held is not None:
                return
            self._held = timer = threading.Timer(HOLD, self._release)
        timer.daemon = True
        timer.start()

    def _release(self) -> None:
        with self._lock:
            if self._held is None:  # closed meanwhile
                return
            self._held = None
        self.report(held=True)

    def _report_windowed(self, lead: float) -> None:
        """Only the reach (the time if idle, else when it went busy) matters, and only
        once it is lead/4 further on or a heartbeat is due."""
        if self.activity is None:
            t, idle, since = self.clock.now(), True, 0.0
        else:
            t, idle, since = self.activity.standing()
        reach = t if idle else since
        with self._lock:
            wall = time.monotonic()
            if (reach, idle) == self._reported or (
                    self._reported and reach < self._reach + lead / 4
                    and wall - self._reported_at < HEARTBEAT):
                return
            self._reported, self._reported_at, self._reach = (reach, idle), wall, reach
            self._count += 1
            count = self._count
        self._send(ClockReached(t=t, idle=idle, since=since, n=count))

    def _send(self, reached: ClockReached) -> None:
        self._audience.put(reached.encode()[0])
        local = self.local
        if local is not None:
            local(self.name, reached)

    def close(self) -> None:
        with self._lock:
            held, self._held = self._held, None
        if held is not None:
            held.cancel()
        for entity in self._entities:
            entity.undeclare()


def _taken_all(reports: dict[str, ClockReached], follower: str) -> bool:
    """Whether ``follower`` has taken every delivery the others say they sent its node."""
    node = node_of(follower)
    expected = sum(r.sent.get(node, 0) for r in reports.values())
    taken = sum(r.received for name, r in reports.items() if node_of(name) == node)
    return taken >= expected


class ClockDriver:
    """The clock source's side: publish the ticks, in lockstep with the followers if led.

    ``follower``: this container's own, which it moves and hears directly."""

    def __init__(self, session: zenoh.Session, deployment: str, spec: ClockEntry,
                 *, patience: float = PATIENCE, follower: ClockFollower | None = None) -> None:
        self.session = session
        self.deployment = deployment
        self.spec = spec
        self.patience = patience
        self.follower = follower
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
            followers = self._follow(expected)
        local = self.follower
        publisher = self.session.declare_publisher(
            keys.clock(self.deployment), encoding=protocol.encoding_of(ClockTick),
            congestion_control=zenoh.CongestionControl.BLOCK,
            allowed_destination=(zenoh.Locality.REMOTE if local is not None
                                 else zenoh.Locality.ANY))
        audience = Audience(publisher)
        launcher = LauncherWatch(self.session, self.deployment)
        self._entities += [audience, publisher, launcher]
        rate = self.spec.rate

        def publish(t: float, wake: bool = False) -> None:
            launcher.hold(t, self.stop)
            listed = followers.listed() if followers is not None and followers.exact else None
            audience.put(ClockTick(t=t, rate=rate, wake=wake, followers=listed).encode()[0])
            if local is not None:
                local.listed = listed or []
                if wake:
                    local.wake(t)
                else:
                    local.advance(t, inline=True)

        pacer = TickPacer(self.spec.step, rate, followers=followers)
        try:
            pacer.run(publish, self.stop)
        finally:
            log.info("clock: %s", pacer.summary())

    def _follow(self, expected: list[str] | None) -> Followers:
        assert self.spec.lead is not None
        followers = Followers(self.spec.lead, patience=self.patience)
        for name in expected or []:
            followers.expect(name)
        strangers: set[str] = set()

        def container_gone(sample: zenoh.Sample) -> None:
            # once the clock is stopped, containers going is the run's shutdown, not a loss
            if sample.kind == zenoh.SampleKind.DELETE and not self.stop.is_set():
                node, handle = keys.parse_container_alive(str(sample.key_expr))
                followers.lost(f"{node}/{handle}")

        self._entities.append(self.session.liveliness().declare_subscriber(
            keys.container_alive(self.deployment), container_gone))

        def hear(name: str, reached: ClockReached | None, answer: bool = False) -> None:
            if answer and reached is not None and expected is None:
                followers.expect(name)
            if reached is not None and followers.knows(name):
                followers.report(name, reached)
            elif name not in strangers:
                strangers.add(name)
                log.warning("clock: ignoring reports from %s (%s)", name,
                            "not a container of this launch" if reached is not None
                            else "they do not decode")

        def heard(sample: zenoh.Sample, answer: bool = False) -> None:
            try:
                reached: ClockReached | None = ClockReached.decode(sample.payload.to_bytes())
            except DecodeError:
                reached = None
            hear(keys.follower_of(str(sample.key_expr)), reached, answer)

        if self.follower is not None:
            self.follower.local = hear
        if self.follower is None or self.spec.lead != 0:  # exact: it forwards what it hears
            # its own container's follower it hears directly, so its reports go nowhere
            # when no other container listens (zccm/runtime/audience.py)
            self._entities.append(self.session.declare_subscriber(
                keys.clock_reached(self.deployment), heard,
                allowed_origin=(zenoh.Locality.REMOTE if self.follower is not None
                                else zenoh.Locality.ANY)))
        for reply in self.session.get(keys.clock_reached(self.deployment), timeout=2.0):
            if reply.ok is not None:
                heard(reply.ok, answer=True)
        return followers

    def close(self) -> None:
        self.stop.set()
        if self.follower is not None:
            self.follower.local = None
        for entity in self._entities:
            entity.undeclare()


class LauncherWatch:
    """Whether a launcher of the run is seen (its claims' liveliness tokens). Once one was,
    simulated time waits while none is: the launcher records the run, on its own host, and
    may come back within the domain's operator grace (after which the node managers end the
    run). A run no launcher ever claimed (a container of a test) never waits."""

    def __init__(self, session: zenoh.Session, deployment: str) -> None:
        self._present: set[str] = set()
        self._seen = False
        self._changed = threading.Condition()
        self._subscriber = session.liveliness().declare_subscriber(
            keys.launch_claims(deployment), self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._changed:
            if sample.kind == zenoh.SampleKind.PUT:
                self._present.add(str(sample.key_expr))
                self._seen = True
            else:
                self._present.discard(str(sample.key_expr))
            self._changed.notify_all()

    def hold(self, t: float, stop: threading.Event) -> None:
        """Return while a launcher is seen, or none ever was; else once one is, or on
        ``stop``."""
        with self._changed:
            if self._present or not self._seen:
                return
        since = time.monotonic()
        log.warning("clock: no launcher of the run is seen: simulated time holds at %.2f s "
                    "until one is", t)
        with self._changed:
            while not self._present and not stop.is_set():
                self._changed.wait(0.1)
        if not stop.is_set():
            log.info("clock: a launcher is seen again after %.1f s: simulated time goes on",
                     time.monotonic() - since)

    def undeclare(self) -> None:
        self._subscriber.undeclare()


@dataclass
class Standing:
    """A follower's last report, and the wall time it last moved on."""

    report: ClockReached
    moved: float


class Followers:
    """Where each following container is, and a wait for the slowest.

    A follower is waited for while it lives: through a link outage shorter than the domain's
    lease, simulated time stands still. One whose container is gone (its liveliness ended: it
    exited, or its host was silent for the lease) or that does not move for ``patience`` wall
    seconds (a handler stuck for long) is no longer waited for, with a warning, until it
    reports again: the clock slows for the slowest, it never stops for good.
    """

    def __init__(self, lead: float, *, patience: float = PATIENCE, settle: float = SETTLE) -> None:
        self.lead = lead
        self.patience = patience
        self.settle = settle
        self._standing: dict[str, Standing] = {}
        self._ignored: set[str] = set()
        self._lost = 0  # deliveries sent and never taken, counted once settled
        self._given_up_at = -math.inf  # wall time a follower was last given up
        self._changed = threading.Condition()
        self._last_change = time.monotonic()

    @property
    def exact(self) -> bool:
        return self.lead == 0

    def expect(self, follower: str) -> None:
        with self._changed:
            self._standing.setdefault(follower, Standing(ClockReached(t=0.0, idle=False),
                                                         time.monotonic()))

    def knows(self, follower: str) -> bool:
        return follower in self._standing

    def report(self, follower: str, reached: ClockReached) -> None:
        """A report only replaces an older one: a late answer cannot take a follower back."""
        with self._changed:
            now = time.monotonic()
            before = self._standing.get(follower)
            if before is not None and reached.n and reached.n <= before.report.n:
                return
            old = before.report if before is not None else None
            moved = old is None or reached.t > old.t or (
                reached.idle, reached.received, reached.sent) != (old.idle, old.received,
                                                                  old.sent)
            self._standing[follower] = Standing(
                reached, now if moved or before is None else before.moved)
            self._last_change = now
            if follower in self._ignored and old is not None and reached.t > old.t:
                self._ignored.discard(follower)
                log.info("clock: %s reports again (at %.3f s)", follower, reached.t)
            self._changed.notify_all()

    def lost(self, follower: str) -> None:
        with self._changed:
            if follower in self._standing and follower not in self._ignored:
                self._ignored.add(follower)
                self._given_up_at = time.monotonic()
                log.warning("clock: going on without %s: its container is gone", follower)
            self._changed.notify_all()

    def wait_for(self, t: float, stop: threading.Event,
                 *, wake: Callable[[], None] = lambda: None) -> tuple[bool, float]:
        """Block until the clock may go past t: (whether that took a wait, the earliest time
        a follower has something due, inf if none says). Exact: every follower idle at t
        with every delivery taken, and then, if some have threads asleep until t, ``wake``
        once and the same again; windowed: every follower within ``lead`` of t."""
        waited = woken = False
        asked = time.monotonic()  # none could move on before: patience runs from here
        with self._changed:
            while not stop.is_set():
                now = time.monotonic()
                late = self._late(t)
                if not late and self._in_flight(now):
                    waited = True
                    self._changed.wait(0.05)
                    continue
                if not late and self.exact and self._waking():
                    if not woken:
                        woken = True
                        self._changed.release()
                        try:
                            wake()
                        finally:
                            self._changed.acquire()
                        continue
                    waited = True
                    self._changed.wait(0.05)
                    continue
                if not late:
                    return waited, self._next_due()
                patience = self.patience
                if now - self._given_up_at < self.patience * RIDE_OUT:
                    patience *= RIDE_OUT
                for name in late:
                    standing = self._standing[name]
                    if now - max(standing.moved, asked) > patience:
                        self._ignored.add(name)
                        self._given_up_at = now
                        log.warning("clock: going on without %s: no progress for %g s (at"
                                    " %.3f s of %.3f s)", name, patience,
                                    standing.report.t, t)
                waited = True
                self._changed.wait(0.05)
        return waited, math.inf

    def _late(self, t: float) -> list[str]:
        live = [(name, self._standing[name].report) for name in self._live()]
        if self.exact:
            return [name for name, r in live if not (r.idle and r.t >= t)]
        due = t - self.lead - 1e-9  # the tolerance: sums of steps are not exact
        return [name for name, r in live if (r.t if r.idle else r.since) < due]

    def _in_flight(self, now: float) -> bool:
        """Exact only: sent deliveries not yet taken; after ``settle`` still, they are
        counted lost (the sink went away, or Zenoh dropped them) and not waited for again.
        What goes to a node no longer waited for is not counted: it would never be taken,
        and each instant would wait ``settle`` for it."""
        if not self.exact:
            return False
        sinks = {node_of(name) for name in self._live()}
        gap = missing({name: s.report for name, s in self._standing.items()}, sinks)
        if gap == self._lost:
            return False
        if now - self._last_change < self.settle:
            return True
        log.warning("clock: %d deliveries sent were never taken in %g s; going on without"
                    " them", gap - self._lost, self.settle)
        self._lost = gap
        return False

    def listed(self) -> list[str]:
        """The followers waited for now."""
        with self._changed:
            return self._live()

    def _live(self) -> list[str]:
        return [name for name in self._standing if name not in self._ignored]

    def _waking(self) -> bool:
        return any(s.report.waking for name, s in self._standing.items()
                   if name not in self._ignored)

    def _next_due(self) -> float:
        dues = [s.report.next for name, s in self._standing.items()
                if name not in self._ignored and s.report.next is not None]
        return min(dues, default=math.inf)


class TickPacer:
    """Produces sim times step by step, paced at ``rate`` times wall speed (None: as fast as
    the followers go).

    Exact, the next tick is the first step at or after the earliest instant a follower has
    something due, so simulated time with nothing due costs no round trips. If the publisher
    falls behind by more than ``max_lag`` wall seconds, or waits for its ``followers``, the
    schedule is reset rather than bursting to catch up: sim time slows down, it never jumps.
    """

    def __init__(self, step: float, rate: float | None, *, max_lag: float = 0.1,
                 followers: Followers | None = None) -> None:
        if step <= 0 or (rate is not None and rate <= 0):
            raise ValueError("clock step and rate must be positive")
        self.step = step
        self.rate = rate
        self.max_lag = max_lag
        self.followers = followers
        self.ticks = 0
        self.t = 0.0
        self.waiting = 0.0  # wall s spent waiting for the followers
        self.publishing = 0.0  # wall s spent putting ticks (and moving the local follower)
        self.started = time.monotonic()

    def summary(self) -> str:
        wall = time.monotonic() - self.started
        per = 1e6 / max(self.ticks, 1)
        return (f"{self.ticks} ticks to {self.t:.2f} s of sim time in {wall:.2f} s: per tick"
                f" {self.waiting * per:.0f} µs waiting for followers, {self.publishing * per:.0f}"
                f" µs putting it")

    def run(self, publish: Callable[..., None], stop: threading.Event) -> None:
        """``publish(t)`` a tick; exact, also ``publish(t, wake=True)``: the instant t is
        done, its sleepers may wake."""
        t = 0.0
        wall_origin = self.started = time.monotonic()
        sim_origin = 0.0
        followers = self.followers
        while not stop.is_set():
            waited, due = False, math.inf
            if followers is not None:
                began = time.monotonic()
                if followers.exact:
                    waited, due = followers.wait_for(
                        t, stop, wake=functools.partial(publish, t, wake=True))
                else:
                    waited, _ = followers.wait_for(t + self.step, stop)
                self.waiting += time.monotonic() - began
            if waited:
                wall_origin, sim_origin = time.monotonic(), t
            t = self._next(t, due)
            if self.rate is not None:
                delay = wall_origin + (t - sim_origin) / self.rate - time.monotonic()
                if delay > 0:
                    if stop.wait(delay):
                        return
                elif -delay > self.max_lag:
                    wall_origin, sim_origin = time.monotonic(), t
            if stop.is_set():
                return
            began = time.monotonic()
            publish(t)
            self.publishing += time.monotonic() - began
            self.ticks, self.t = self.ticks + 1, t

    def _next(self, t: float, due: float) -> float:
        """One step on, or on to the first step at or after ``due``. Steps are added one by
        one, as the clock always has, so a tick lands on the same float whether or not
        the steps between were sent; a jump of more than a million steps is made at once."""
        step = self.step
        t += step
        if not math.isfinite(due):
            return t
        if due - t > 1e6 * step:
            t += math.floor((due - t) / step - 1) * step
        while t < due:
            t += step
        return t
