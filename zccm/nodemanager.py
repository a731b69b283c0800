"""`zccm node NAME`: the daemon of one host, starting that node's containers on request.

A launcher anywhere in the domain sends it an ``Assignment`` (``start``), asks whether the
container lives (``status``) and ends it (``stop``). The daemon owns its containers: when it
stops, they stop.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading

import zenoh

from . import keys, protocol
from .domain import Domain, open_session
from .errors import DecodeError
from .hosts import LocalHost
from .protocol import Ack, Assignment, ContainerHandle, ContainerStatus

log = logging.getLogger("zccm.node")


class NodeManager:
    def __init__(self, session: zenoh.Session, node: str) -> None:
        self.session = session
        self.node = node
        self.containers: dict[str, LocalHost] = {}
        self._lock = threading.Lock()
        self._entities = [
            session.declare_queryable(keys.node_manager(node, op), handler)
            for op, handler in (("start", self._on_start), ("status", self._on_status),
                                ("stop", self._on_stop))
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
        host = LocalHost(self.node, lambda line: print(line, file=sys.stderr, flush=True))
        host.start(assignment)
        assert host.process is not None
        handle = str(host.process.pid)
        with self._lock:
            self.containers[handle] = host
        log.info("%s: started container %s for %s", self.node, handle,
                 assignment.plan.get("name"))
        protocol.answer(query, ContainerHandle(handle=handle))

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
        protocol.answer(query, ContainerStatus(alive=bool(host and host.alive()),
                                               exit_code=host.exit_code() if host else None))

    def _on_stop(self, query: zenoh.Query) -> None:
        request = self._handle_of(query)
        if request is None:
            return
        with self._lock:
            host = self.containers.pop(request.handle, None)

        def stop() -> None:
            if host is not None:
                host.stop(request.grace)
            protocol.answer(query, Ack(done=host is not None))

        threading.Thread(target=stop, daemon=True).start()

    def close(self) -> None:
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
    session = open_session(domain, node)
    manager = NodeManager(session, node)
    print(f"node manager '{node}' ready", file=sys.stderr, flush=True)
    try:
        while not stop.is_set():
            stop.wait(0.5)
    finally:
        manager.close()
        session.close()
    return 0
