"""A container: one process, one Zenoh session, hosting the instances of one logical node.

It is started by ``zccm launch`` or by a node manager, with its ``Assignment`` as JSON on
stdin. It creates its instances, follows the deployment clock (and drives it if it hosts the
clock's source), restarts an instance on request, and on SIGTERM passivates and removes
everything.
"""

from __future__ import annotations

import ctypes
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from zccm.deploy import registry
from zccm.deploy.domain import Domain, open_session
from zccm.deploy.wiring import NodePart
from zccm.errors import DecodeError, UnknownType, ZccmError
from zccm.model.clock import Clock, SimClock, WallClock
from zccm.model.component import Component
from zccm.model.lifecycle import LIVE_STATES, State, Transition
from zccm.model.ports import EventSink
from zccm.runtime.batching import Flusher
from zccm.runtime.instance import InstanceRuntime
from zccm.runtime.lockstep import PATIENCE, Activity, ClockDriver, ClockFollower
from zccm.runtime.shm import reuse_freed_frames
from zccm.wire import keys, protocol
from zccm.wire.protocol import (
    Ack,
    Assignment,
    ClockCommand,
    ContainerPhase,
    LogEvent,
    StateReply,
)

log = logging.getLogger("zccm.container")


class LogPublisher(logging.Handler):
    """Publishes the records of this container's component loggers (``zccm.INSTANCE``) as
    ``LogEvent``s on the instance's admin events (kind ``log``), where recordings and the
    live view find them. A record logged while publishing one is not published again."""

    def __init__(self, container: Container) -> None:
        super().__init__(logging.INFO)
        self.container = container
        self.busy = threading.local()

    def emit(self, record: logging.LogRecord) -> None:
        instance = record.name.removeprefix("zccm.")
        if instance not in self.container.runtimes or getattr(self.busy, "on", False):
            return
        self.busy.on = True
        try:
            event = LogEvent(stamp=self.container.clock.now(), level=record.levelname,
                             logger=record.name, message=record.getMessage(),
                             file=record.pathname, line=record.lineno)
            self.container.session.put(
                keys.admin_events(self.container.part.deployment, instance, "log"),
                event.encode()[0], encoding=protocol.encoding_of(LogEvent))
        except Exception:  # a closed session at shutdown: the record is on stderr anyway
            pass
        finally:
            self.busy.on = False


class Container:
    """The instances of one node's part of a plan, over one session: it builds them, links
    those that hand events over, follows (or drives) the deployment clock, restarts an
    instance on request and retires them all at shutdown."""

    def __init__(self, session: zenoh.Session, part: NodePart, out_dir: Path, *,
                 patience: float = PATIENCE, domain: Domain | None = None,
                 types: dict[str, type[Component]] | None = None) -> None:
        """``domain``: where the plan's nodes are, for shared memory; None, the embedded one.
        ``types``: the part's component types (``component_types``), or None to import
        them here."""
        self.session = session
        self.part = part
        node, deployment, clock_entry = part.node, part.deployment, part.clock
        domain = domain or Domain()
        self.shared_nodes = frozenset(
            n for n in part.nodes if n == node or domain.listens_here(n)
        ) if domain.shared_memory else frozenset()
        self.flusher = Flusher() if domain.batching else None
        self.types = types if types is not None else component_types(part)
        self.out_dir = out_dir
        self.stopped = threading.Event()
        self._lock = threading.Lock()
        self.absent = frozenset(part.absent)
        self._entities: list[Any] = []
        self.runtimes: dict[str, InstanceRuntime] = {}
        self.follower: ClockFollower | None = None
        self.driver: ClockDriver | None = None
        self.activity: Activity | None = None
        self.clock: Clock
        if clock_entry is not None:
            clock = self.clock = SimClock(sleepers_last=clock_entry.lead == 0)
            if clock_entry.lead is not None:
                self.activity = clock.busy = Activity(clock)
            self.follower = ClockFollower(session, deployment, node, clock_entry, clock,
                                          self.activity)
        else:
            self.clock = WallClock()
        hosted = [w.instance for w in part.instances]
        # handed over only in lockstep, where the clock waits for the sink anyway; on a
        # wall clock a slow sink must not hold up its source (nor skip less, latest-only)
        self.nearby = frozenset(hosted) if self.activity is not None else frozenset()
        for name in hosted:
            self.runtimes[name] = self._instance(name)
            self._entities.append(session.declare_queryable(
                keys.admin(deployment, name, "restart"), self._on_restart))
        self._link()
        if clock_entry and clock_entry.source in self.runtimes:
            self.driver = ClockDriver(session, deployment, clock_entry, patience=patience,
                                      follower=self.follower)
            self._entities.append(session.declare_queryable(
                keys.clock_control(deployment), self._on_clock_control))
        self._entities.append(session.declare_queryable(
            keys.container_control(deployment, node, "shutdown"), self._on_shutdown))
        self.logs = LogPublisher(self)
        logging.getLogger("zccm").addHandler(self.logs)
        # last, once everything it serves exists: what "this container is alive" means
        self._entities.append(session.liveliness().declare_token(
            keys.container_alive(deployment, node, str(os.getpid()))))

    def _instance(self, name: str, restarts: int = 0) -> InstanceRuntime:
        wiring = self.part.wiring(name)
        return InstanceRuntime(self.session, wiring, self.types[wiring.type], self.clock,
                               self.out_dir, restarts=restarts, activity=self.activity,
                               shared_nodes=self.shared_nodes, flusher=self.flusher,
                               absent=self.absent, nearby=self.nearby)

    def _link(self) -> None:
        """Connect each source to the sinks of this container it feeds
        (zccm/runtime/handover.py)."""
        for runtime in list(self.runtimes.values()):
            for port, publisher in runtime.publishers.items():
                publisher.local[:] = [
                    self.runtimes[sink.instance].local_sinks[sink.port]
                    for sink in runtime.wiring.sinks_of(port)
                    if sink.instance in self.runtimes and not sink.effects
                    and sink.port in self.runtimes[sink.instance].local_sinks]

    def _on_clock_control(self, query: zenoh.Query) -> None:
        assert self.driver is not None
        if not protocol.names_one_key(query):
            return
        try:
            command = protocol.request_of(query, ClockCommand)
        except DecodeError as exc:
            protocol.refuse(query, "InvalidRequest", f"clock control: {exc}")
            return
        if command.action == "stop":
            self.driver.stop.set()
        elif self.driver.started:
            protocol.refuse(query, "ClockRunning", f"the clock of {self.part.deployment} is"
                            " already running; one driver per deployment")
            return
        else:
            self.driver.start(command.followers)
        protocol.answer(query, Ack())

    # -- restarts and shutdown -----------------------------------------------------------
    def _on_restart(self, query: zenoh.Query) -> None:
        if not protocol.names_one_key(query):
            return
        name, _ = keys.admin_op(str(query.key_expr))
        threading.Thread(target=self._restart, args=(name, query), daemon=True).start()

    def _restart(self, name: str, query: zenoh.Query) -> None:
        with self._lock:
            old = self.runtimes[name]
            try:
                _retire(old)
                fresh = self._instance(name, restarts=old.restarts + 1)
                self.runtimes[name] = fresh
                self._link()
                fresh.transition(Transition.CONFIGURE)
                fresh.transition(Transition.ACTIVATE)
            except Exception as exc:
                protocol.refuse(query, type(exc).__name__, str(exc))
                return
        protocol.answer(query, StateReply(state=fresh.state.value, restarts=fresh.restarts))

    def _on_shutdown(self, query: zenoh.Query) -> None:
        if not protocol.names_one_key(query):
            return
        protocol.answer(query, Ack())
        self.stopped.set()

    def shutdown(self) -> None:
        """Passivate and remove every instance (reverse start order), then close."""
        if self.driver is not None:
            self.driver.close()
        order = [w.instance for w in reversed(self.part.instances)]
        logging.getLogger("zccm").removeHandler(self.logs)
        with self._lock:
            for name in order:
                _retire(self.runtimes[name])
            for entity in self._entities:
                entity.undeclare()
            if self.follower is not None:
                self.follower.close()
        for name in order:
            self.runtimes[name].join()
        if self.flusher is not None:
            self.flusher.close()


def component_types(part: NodePart) -> dict[str, type[Component]]:
    """The class of each type the part names. The launcher found them all, so a type that
    does not import here is a host without the plan's code (UnknownType says which)."""
    return {w.type: registry.resolve(w.type) for w in part.instances}


def receives_frames(types: dict[str, type[Component]]) -> bool:
    """Whether any of these types has a sink of frames (a blob message type)."""
    return any(isinstance(port, EventSink) and port.type.__blob_field__ is not None
               for cls in types.values() for port in cls.ports().values())


def _retire(runtime: InstanceRuntime) -> None:
    try:
        if runtime.state in LIVE_STATES:
            runtime.transition(Transition.PASSIVATE)
        if runtime.state is not State.REMOVED:
            runtime.transition(Transition.REMOVE)
    except Exception as exc:  # an instance that fails to stop must not keep the others alive
        log.warning("%s: did not stop cleanly: %s", runtime.name, exc)
        runtime.close()


def _die_with_parent() -> None:
    """Ask Linux to SIGTERM this process when its parent dies, so none is left behind."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _phase(phase: str, instances: list[str] | None = None) -> None:
    """Tell whoever started this container what it does now (zccm/launch/hosts.py)."""
    line = ContainerPhase(phase=phase, instances=instances or []).encode()[0].decode()
    print(line, flush=True)


def main() -> int:
    """Entry point of ``zccm container``: read the assignment from stdin and serve it."""
    _die_with_parent()
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        assignment = Assignment.decode(sys.stdin.read().encode())
        domain = Domain.model_validate(assignment.domain)
        part = NodePart.model_validate(assignment.part)
    except (DecodeError, ValueError) as exc:  # started by hand, with a bad stdin
        print(f"error: `zccm container` reads the assignment its launcher sends: {exc}",
              file=sys.stderr, flush=True)
        return 2
    registry.add_search_path(Path(assignment.search_path))
    _phase("importing the plan's components")
    try:
        types = component_types(part)
    except UnknownType as exc:  # this host lacks the plan's code
        print(f"error: node {part.node}: {exc}", file=sys.stderr, flush=True)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    # A terminal's Ctrl-C reaches the whole process group: the launcher (or node manager)
    # that started this container ends it in order, passivated and its counters read, so
    # the container leaves SIGINT to it rather than vanishing under it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if receives_frames(types):
        reuse_freed_frames()  # before the session's threads: shm.reuse_freed_frames says why
    _phase("connecting to the domain")
    try:
        session = open_session(domain, node=assignment.node)
    except ZccmError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return 1
    try:
        _phase("creating its instances")
        container = Container(session, part, Path(assignment.out_dir),
                              patience=domain.patience, domain=domain, types=types)
        _phase("ready", list(container.runtimes))
        while not (stop.is_set() or container.stopped.is_set()):
            stop.wait(0.2)
        container.shutdown()
    finally:
        time.sleep(0.05)  # let the last state announcements leave
        session.close()
    return 0
