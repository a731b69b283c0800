"""`zccm node NAME`: the daemon of one host, starting that node's containers on request.

A launcher anywhere in the domain sends it an ``Assignment`` (``start``), asks whether the
container lives (``status``) and ends it (``stop``). The daemon owns its containers: when it
stops, they stop; and when the launcher of a container is gone (its claim's liveliness
ended: it exited without stopping them, or its host was silent for the lease) for the
domain's ``orphan_grace``, it stops that container, so no launch leaves one running.

It is also where launchers on different hosts meet: it runs a deployment's part for one
launch at a time, and refuses (``NodeBusy``) to start one for another launcher while a
container of that deployment lives, naming the launch it runs. Checked and started under
one lock, so two launchers asking at once cannot both pass, however close together.

A run whose launcher is gone can be adopted (`zccm launch --adopt`): ``runs`` says what it
runs and for whom, ``adopt`` hands a container to a new launcher's claim, refused while the
old claim is seen. From then on a stop from the old launcher is refused (``Adopted``), so a
launcher that comes back from a cut cannot end the run its successor took over. What it
ended on its own (the orphan grace) it keeps, with the reason, for ``runs`` to tell.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
import time
from typing import NamedTuple

import zenoh

from zccm.deploy.domain import Domain, open_session
from zccm.errors import DecodeError
from zccm.launch.claims import Holder, has_launcher, holder_of_claim, refusal
from zccm.launch.hosts import LocalHost
from zccm.wire import keys, protocol
from zccm.wire.protocol import (
    Ack,
    Assignment,
    ContainerHandle,
    ContainerStatus,
    EndedRun,
    NodeRuns,
    RunningContainer,
)

log = logging.getLogger("zccm.node")
ENDED_KEPT = 20  # runs ended here whose reason `runs` still tells


class Started(NamedTuple):
    """For whom a container runs: its launcher's claim, when it started, its deployment."""

    claim: str | None
    at: float  # monotonic
    deployment: str
    wall: float = 0.0  # Unix time, for the answer to ``runs``


class NodeManager:
    """The daemon of one host: starts, reports on and stops that node's containers for
    launchers elsewhere, and ends those whose launcher has gone."""

    def __init__(self, session: zenoh.Session, node: str, *, orphan_grace: float = 10.0) -> None:
        self.session = session
        self.node = node
        self.orphan_grace = orphan_grace
        self.containers: dict[str, LocalHost] = {}
        self._started: dict[str, Started] = {}  # by handle
        self._claims_seen: set[str] = set()
        self._claims_gone: dict[str, float] = {}
        self.ended: list[EndedRun] = []
        self._adopted: dict[str, Started] = {}  # a claim given up by adoption: its successor
        self._lock = threading.Lock()
        self._claims = session.liveliness().declare_subscriber(
            keys.launch_claim("*", node, "*"), self._on_claim, history=True)
        self._entities = [
            session.declare_queryable(keys.node_manager(node, op), handler)
            for op, handler in (("start", self._on_start), ("status", self._on_status),
                                ("stop", self._on_stop), ("runs", self._on_runs),
                                ("adopt", self._on_adopt))
        ]
        self._token = session.liveliness().declare_token(keys.node_alive(node))

    def _on_start(self, query: zenoh.Query) -> None:
        if not protocol.names_one_key(query):
            return
        try:
            assignment = protocol.request_of(query, Assignment)
        except DecodeError as exc:
            protocol.refuse(query, "InvalidAssignment", str(exc))
            return
        if assignment.node != self.node:
            protocol.refuse(query, "InvalidAssignment",
                            f"this is node '{self.node}', not '{assignment.node}'")
            return
        deployment = str(assignment.part.get("deployment"))
        with self._lock:  # one check and start at a time: of two launchers, one is refused
            successor = self._adopted.get(assignment.launcher or "")
            if successor is not None:  # a launcher back from a cut: the run is not its own
                protocol.refuse(query, "Adopted", self._adopted_by(successor))
                return
            other = self._other_launch(deployment, assignment.launcher)
            if other is not None:
                protocol.refuse(query, "NodeBusy", refusal(deployment, self.node, other))
                return
            host = LocalHost(self.node, lambda line: print(line, file=sys.stderr, flush=True))
            host.start(assignment)
            assert host.process is not None
            handle = str(host.process.pid)
            self.containers[handle] = host
            self._started[handle] = Started(assignment.launcher, time.monotonic(), deployment,
                                            time.time())
        log.info("%s: started container %s for %s", self.node, handle,
                 assignment.part.get("deployment"))
        protocol.answer(query, ContainerHandle(handle=handle))

    def _other_launch(self, deployment: str, launcher: str | None) -> Holder | None:
        """Who else runs ``deployment`` here: a live container of it that another launcher
        started (its own are restarts)."""
        for handle, (claim, _, theirs, _) in self._started.items():
            host = self.containers.get(handle)
            if (theirs == deployment and claim != launcher
                    and host is not None and host.running()):
                return holder_of_claim(keys.parse_launch_claim(claim)[1]) if claim else None
        return None

    def _handle_of(self, query: zenoh.Query) -> ContainerHandle | None:
        if not protocol.names_one_key(query):
            return None
        try:
            return protocol.request_of(query, ContainerHandle)
        except DecodeError as exc:
            protocol.refuse(query, "InvalidRequest", str(exc))
            return None

    def _on_status(self, query: zenoh.Query) -> None:
        request = self._handle_of(query)
        if request is None:
            return
        host = self.containers.get(request.handle)
        started = self._started.get(request.handle)
        if host is None or started is None:  # ended; by a launcher that adopted it?
            successor = self._adopted.get(request.launcher or "")
            protocol.answer(query, ContainerStatus(
                alive=False, launcher=successor.claim if successor else None))
            return
        # whether its process runs, not whether its token is seen: a stopped or hung
        # container is still there, and the launcher must have it stopped, not drop it
        protocol.answer(query, host.status().model_copy(update={"launcher": started.claim}))

    def _on_stop(self, query: zenoh.Query) -> None:
        request = self._handle_of(query)
        if request is None:
            return
        with self._lock:
            started = self._started.get(request.handle)
            if (started is not None and request.launcher is not None
                    and started.claim != request.launcher):
                protocol.refuse(query, "Adopted", self._adopted_by(started))
                return
            host = self.containers.pop(request.handle, None)
            self._started.pop(request.handle, None)

        def stop() -> None:
            if host is not None:
                host.stop(request.grace)
            protocol.answer(query, Ack(done=host is not None))

        threading.Thread(target=stop, daemon=True).start()

    def _on_runs(self, query: zenoh.Query) -> None:
        if not protocol.names_one_key(query):
            return
        with self._lock:
            running = [RunningContainer(handle=handle, deployment=started.deployment,
                                        launcher=started.claim, started=started.wall,
                                        launcher_seen=self._claim_seen(started.claim),
                                        alive=handle in self.containers
                                        and self.containers[handle].running())
                       for handle, started in self._started.items()]
            answer = NodeRuns(node=self.node, running=running, ended=list(self.ended))
        protocol.answer(query, answer)

    def _on_adopt(self, query: zenoh.Query) -> None:
        request = self._handle_of(query)
        if request is None:
            return
        with self._lock:
            started = self._started.get(request.handle)
            host = self.containers.get(request.handle)
            if started is None or host is None or not host.running():
                protocol.refuse(query, "NotFound", f"node {self.node} runs no container "
                                f"{request.handle}")
                return
            if not request.launcher or keys.parse_launch_claim(request.launcher)[0] != self.node:
                protocol.refuse(query, "InvalidRequest", "adopt needs the new launcher's claim"
                                f" on node {self.node}")
                return
            if started.claim != request.launcher and self._claim_seen(started.claim):
                protocol.refuse(query, "NodeBusy", has_launcher(
                    started.deployment, self.node, self._holder(started)))
                return
            # its grace counts from now: the new claim may not have reached here yet
            self._started[request.handle] = adopted = started._replace(
                claim=request.launcher, at=time.monotonic())
            if started.claim is not None and started.claim != request.launcher:
                self._adopted[started.claim] = adopted
        log.info("%s: container %s of %s adopted by %s", self.node, request.handle,
                 started.deployment, request.launcher)
        protocol.answer(query, Ack())

    def _claim_seen(self, claim: str | None) -> bool:
        return claim is None or (claim in self._claims_seen and claim not in self._claims_gone)

    @staticmethod
    def _holder(started: Started) -> Holder | None:
        return (holder_of_claim(keys.parse_launch_claim(started.claim)[1])
                if started.claim else None)

    def _adopted_by(self, started: Started) -> str:
        return (f"the run of {started.deployment} on node {self.node} was adopted: it is "
                f"{self._holder(started) or 'held by another launch'} now")

    def _on_claim(self, sample: zenoh.Sample) -> None:
        claim = str(sample.key_expr)
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._claims_seen.add(claim)
                self._claims_gone.pop(claim, None)
            else:
                self._claims_gone[claim] = time.monotonic()

    def reap(self) -> None:
        """Stop the containers whose launcher has been gone for ``orphan_grace``."""
        now = time.monotonic()
        orphans = []
        with self._lock:
            for handle, (claim, started, deployment, _) in list(self._started.items()):
                if claim is None:
                    continue
                gone = self._claims_gone.get(claim)
                if gone is None and claim not in self._claims_seen:
                    gone = started  # its launcher vanished before it was seen
                if gone is not None and now - gone > self.orphan_grace:
                    orphans.append((handle, self.containers.pop(handle, None), now - gone))
                    del self._started[handle]
                    reason = (f"its launcher had been gone for {now - gone:.1f} s, past the "
                              f"domain's operator grace ({self.orphan_grace:g} s)")
                    self.ended = [*self.ended, EndedRun(handle=handle, deployment=deployment,
                                                        at=time.time(), reason=reason)
                                  ][-ENDED_KEPT:]
        for handle, host, silent in orphans:
            if host is not None and host.running():  # a stopped or hung one too
                log.warning("%s: stopping container %s: its launcher has been gone for %.1f s",
                            self.node, handle, silent)
                host.stop()

    def close(self) -> None:
        self._claims.undeclare()
        with self._lock:
            hosts = list(self.containers.values())
            self.containers.clear()
        for host in hosts:
            host.stop()
        for entity in self._entities:
            entity.undeclare()
        self._token.undeclare()


def serve(node: str, domain: Domain) -> int:
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(domain, node=node)
    manager = NodeManager(session, node, orphan_grace=domain.orphan_grace)
    print(f"node manager '{node}' ready", file=sys.stderr, flush=True)
    try:
        while not stop.is_set():
            stop.wait(0.5)
            manager.reap()
    finally:
        manager.close()
        session.close()
    return 0
