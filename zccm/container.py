"""A container: one process, one Zenoh session, hosting the instances of one logical node.

It is started by ``zccm launch`` or by a node manager, with its assignment (the checked plan
document, the node, the domain, the output folder) as JSON on stdin. It creates its
instances, answers their admin facets, drives the deployment clock if it hosts the clock's
source, restarts an instance on request, and on SIGTERM passivates and removes everything.
"""

from __future__ import annotations

import ctypes
import json
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from . import keys
from .clock import Clock, Followers, SimClock, TickPacer, WallClock
from .domain import Domain, open_session
from .lifecycle import LIVE_STATES, State, Transition
from .message import ClockTick
from .plan import Plan, plan_from_document
from .runtime import JSON, InstanceRuntime, _error

log = logging.getLogger("zccm.container")
HEARTBEAT = 0.2  # s of wall time between progress reports, at the most


class Container:
    def __init__(self, session: zenoh.Session, plan: Plan, node: str, out_dir: Path,
                 instances: list[str] | None = None) -> None:
        self.session = session
        self.plan = plan
        self.node = node
        self.out_dir = out_dir
        self.stopped = threading.Event()
        self._clock_stop = threading.Event()
        self._lock = threading.Lock()
        self.clock: Clock = SimClock() if plan.clock else WallClock()
        self._entities: list[Any] = []
        self.runtimes: dict[str, InstanceRuntime] = {}
        self._reported = self._reported_at = 0.0
        self._report_lock = threading.Lock()
        following = plan.clock is not None and plan.clock.lead is not None
        self._on_progress = self._report_progress if following else None
        if plan.clock is not None:
            progress = self._progress_key = keys.clock_progress(plan.name, f"{node}/{os.getpid()}")
            self._progress = session.declare_publisher(progress, encoding=JSON)
            self._entities.append(session.declare_queryable(progress, self._on_progress_query))
            self._entities.append(session.declare_subscriber(keys.clock(plan.name),
                                                             self._on_tick))
        names = instances or plan.instances_on(node)
        for name in names:
            self.runtimes[name] = InstanceRuntime(session, plan, plan.instances[name],
                                                  self.clock, out_dir,
                                                  on_progress=self._on_progress)
            self._entities.append(session.declare_queryable(
                keys.admin(plan.name, name, "restart"), self._on_restart))
        if plan.clock and plan.clock.source in self.runtimes:
            self._entities.append(session.declare_queryable(
                keys.clock_control(plan.name), self._on_clock_control))
        self._entities.append(session.declare_queryable(
            keys.container_control(plan.name, node, "shutdown"), self._on_shutdown))

    # -- the clock -----------------------------------------------------------------------
    def _on_tick(self, sample: zenoh.Sample) -> None:
        """Follow the tick; with a lead, have each instance say how far it has got."""
        assert isinstance(self.clock, SimClock) and self.plan.clock is not None
        t = ClockTick.decode(sample.payload.to_bytes()).t
        self.clock.advance(t)
        if self.plan.clock.lead is not None:
            for runtime in list(self.runtimes.values()):
                runtime.follow(t)

    def _reached(self) -> float:
        live = [r.reached() for r in list(self.runtimes.values()) if r.state is not State.REMOVED]
        return min(live, default=self.clock.now())

    def _on_progress_query(self, query: zenoh.Query) -> None:
        query.reply(self._progress_key, json.dumps(self._reached()), encoding=JSON)

    def _report_progress(self) -> None:
        """Publish the sim time every instance here has reached: in steps of lead/4, and
        at least every HEARTBEAT s, so the pacer knows a follower that is stuck at 0."""
        assert self.plan.clock is not None and self.plan.clock.lead is not None
        reached = self._reached()
        with self._report_lock:
            wall = time.monotonic()
            if (reached < self._reported + self.plan.clock.lead / 4
                    and wall - self._reported_at < HEARTBEAT):
                return
            self._reported, self._reported_at = reached, wall
        self._progress.put(json.dumps(reached))

    def _on_clock_control(self, query: zenoh.Query) -> None:
        assert self.plan.clock is not None
        if (query.payload.to_bytes() if query.payload else b"") == b'"stop"':
            self._clock_stop.set()
            query.reply(query.key_expr, json.dumps({"stopped": True}), encoding=JSON)
            return
        threading.Thread(target=self._drive_clock, daemon=True, name="zccm-clock").start()
        query.reply(query.key_expr, json.dumps({"started": True}), encoding=JSON)

    def _drive_clock(self) -> None:
        """Publish the ticks; with a lead, first learn who follows (each container answers
        with how far it has got), then hear their progress as it comes."""
        clock = self.plan.clock
        assert clock is not None
        followers = None
        if clock.lead is not None:
            followers = Followers(clock.lead)
            prefix = len(keys.clock_progress(self.plan.name, ""))

            def heard(sample: zenoh.Sample) -> None:
                followers.report(str(sample.key_expr)[prefix:],
                                 float(json.loads(sample.payload.to_bytes())))

            self._entities.append(self.session.declare_subscriber(
                keys.clock_progress(self.plan.name), heard))
            for reply in self.session.get(keys.clock_progress(self.plan.name), timeout=2.0):
                if reply.ok is not None:
                    heard(reply.ok)
        pacer = TickPacer(clock.step, clock.rate, followers=followers)
        publisher = self.session.declare_publisher(
            keys.clock(self.plan.name), encoding=zenoh.Encoding(ClockTick.wire_encoding()),
            congestion_control=zenoh.CongestionControl.BLOCK)

        def publish(t: float) -> None:
            publisher.put(ClockTick(t=t, rate=clock.rate).encode()[0])

        pacer.run(publish, self._clock_stop)

    # -- restarts and shutdown -----------------------------------------------------------
    def _on_restart(self, query: zenoh.Query) -> None:
        name = str(query.key_expr).split("/")[2]
        threading.Thread(target=self._restart, args=(name, query), daemon=True).start()

    def _restart(self, name: str, query: zenoh.Query) -> None:
        with self._lock:
            old = self.runtimes[name]
            try:
                _retire(old)
                fresh = InstanceRuntime(self.session, self.plan, self.plan.instances[name],
                                        self.clock, self.out_dir, restarts=old.restarts + 1,
                                        on_progress=self._on_progress)
                self.runtimes[name] = fresh
                fresh.transition(Transition.CONFIGURE)
                fresh.transition(Transition.ACTIVATE)
            except Exception as exc:
                query.reply_err(_error(type(exc).__name__, str(exc)))
                return
        query.reply(query.key_expr, json.dumps({"state": fresh.state.value,
                                                "restarts": fresh.restarts}), encoding=JSON)

    def _on_shutdown(self, query: zenoh.Query) -> None:
        query.reply(query.key_expr, json.dumps({"stopping": True}), encoding=JSON)
        self.stopped.set()

    def shutdown(self) -> None:
        """Passivate and remove every instance (reverse start order), then close."""
        self._clock_stop.set()
        order = [n for n in reversed(self.plan.start_order()) if n in self.runtimes]
        with self._lock:
            for name in order:
                _retire(self.runtimes[name])
            for entity in self._entities:
                entity.undeclare()


def _retire(runtime: InstanceRuntime) -> None:
    try:
        if runtime.state in LIVE_STATES:
            runtime.transition(Transition.PASSIVATE)
        if runtime.state is not State.REMOVED:
            runtime.transition(Transition.REMOVE)
    except Exception as exc:  # an instance that fails to stop must not keep the others alive
        log.warning("%s: did not stop cleanly: %s", runtime.spec.name, exc)
        runtime.close()


def _die_with_parent() -> None:
    """Ask Linux to SIGTERM this process when its parent dies, so none is left behind."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def main() -> int:
    """Entry point of ``zccm container``: read the assignment from stdin and serve it."""
    _die_with_parent()
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")
    assignment = json.loads(sys.stdin.read())
    node = assignment["node"]
    domain = Domain.model_validate(assignment["domain"])
    plan = plan_from_document(assignment["plan"], assignment["source"],
                              Path(assignment["search_path"]))
    out_dir = Path(assignment["out_dir"])
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(domain, node)
    try:
        container = Container(session, plan, node, out_dir, assignment.get("instances"))
        print(json.dumps({"ready": node, "instances": list(container.runtimes)}), flush=True)
        while not (stop.is_set() or container.stopped.is_set()):
            stop.wait(0.2)
        container.shutdown()
    finally:
        time.sleep(0.05)  # let the last state announcements leave
        session.close()
    return 0
