"""Where a node's container runs: a child process here, or one a node manager started.

A container is alive while its liveliness token is seen (``ContainerWatch``), and one here
also while its process runs: the token goes when the container ends, or when Zenoh's session
lease runs out with no word from it (its host cut off, or the process stopped or hung). An
outage shorter than the lease is not seen at all; a request that times out says nothing about
life. A token that went is given ``LAPSE_GRACE`` before the container counts as gone, so that
one ending on its own is seen ended, not stalled.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import zenoh

from zccm.errors import AdminError
from zccm.wire import keys, protocol
from zccm.wire.protocol import Ack, Assignment, ContainerHandle, ContainerStatus

LineSink = Callable[[str], None]
LAPSE_GRACE = 2.0  # s


def container_command() -> list[str]:
    return [sys.executable, "-m", "zccm", "container"]


class LocalHost:
    """A container process started and owned by this process. With a ``watch``, a process
    that lives on after its liveliness token lapsed (stopped, or hung so that its session
    missed the lease) is not alive: its status then says the process is there."""

    def __init__(self, node: str, on_line: LineSink, *,
                 watch: ContainerWatch | None = None) -> None:
        self.node = node
        self.on_line = on_line
        self.watch = watch
        self.process: subprocess.Popen[str] | None = None

    def start(self, assignment: Assignment) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.process = subprocess.Popen(
            container_command(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, env=env)
        assert self.process.stdin is not None
        self.process.stdin.write(assignment.encode()[0].decode())
        self.process.stdin.close()
        threading.Thread(target=self._forward, daemon=True, name=f"log-{self.node}").start()

    def _forward(self) -> None:
        assert self.process is not None and self.process.stdout is not None
        for line in self.process.stdout:
            line = line.rstrip()
            if line and not line.startswith('{"ready"'):
                self.on_line(f"[{self.node}] {line}")

    @property
    def pid(self) -> str:
        """How the container names itself to the clock (with its node)."""
        return str(self.process.pid) if self.process is not None else ""

    def alive(self) -> bool:
        if self.process is None or self.process.poll() is not None:
            return False
        lapsed = None if self.watch is None else self.watch.lapsed(self.node, self.pid)
        return lapsed is None or lapsed < LAPSE_GRACE

    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def exit_code(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def status(self, timeout: float = 1.0) -> ContainerStatus:
        """A child process always has one: it cannot be out of reach."""
        return ContainerStatus(alive=self.running(), exit_code=self.exit_code())

    def stop(self, grace: float = 5.0) -> None:
        if self.process is None or self.process.poll() is not None:
            return
        self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(grace)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


class ContainerWatch:
    """The containers of one deployment that are alive, from their liveliness tokens."""

    def __init__(self, session: zenoh.Session, deployment: str) -> None:
        self._present: set[tuple[str, str]] = set()
        self._gone: dict[tuple[str, str], float] = {}  # when a token that was seen went
        self._lock = threading.Lock()
        self._subscriber = session.liveliness().declare_subscriber(
            keys.container_alive(deployment), self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        container = keys.parse_container_alive(str(sample.key_expr))
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._present.add(container)
                self._gone.pop(container, None)
            else:
                self._present.discard(container)
                self._gone[container] = time.monotonic()

    def present(self, node: str, handle: str) -> bool:
        with self._lock:
            return (node, handle) in self._present

    def lapsed(self, node: str, handle: str) -> float | None:
        """Seconds since the container's token went; None while it is there or never was."""
        with self._lock:
            gone = self._gone.get((node, handle))
        return None if gone is None else time.monotonic() - gone

    def close(self) -> None:
        self._subscriber.undeclare()


class RemoteHost:
    """A container started by the node manager of ``node``, reached over Zenoh."""

    START_GRACE = 30.0  # s a started container has to declare itself

    def __init__(self, session: zenoh.Session, node: str, watch: ContainerWatch) -> None:
        self.session = session
        self.node = node
        self.watch = watch
        self.handle: str | None = None
        self._seen = False
        self._started = 0.0

    @staticmethod
    def answers(session: zenoh.Session, node: str, *, timeout: float = 0.5) -> bool:
        """Whether a node manager of ``node`` answers now (the reply ends early when no one
        in reach has one)."""
        replies = session.liveliness().get(keys.node_alive(node), timeout=timeout)
        return any(reply.ok is not None for reply in replies)

    @staticmethod
    def available(session: zenoh.Session, node: str, timeout: float) -> bool:
        """Whether the node manager of ``node`` is seen within ``timeout``: its token
        arrives as soon as the link to its host is up, however slow that link is."""
        seen = threading.Event()
        subscriber = session.liveliness().declare_subscriber(
            keys.node_alive(node), lambda s: seen.set() if s.kind == zenoh.SampleKind.PUT
            else None, history=True)
        try:
            return seen.wait(timeout)
        finally:
            subscriber.undeclare()

    def start(self, assignment: Assignment) -> None:
        self.handle = protocol.ask(self.session, keys.node_manager(self.node, "start"),
                                   ContainerHandle, request=assignment, timeout=10.0).handle
        self._started = time.monotonic()

    @property
    def pid(self) -> str:
        """The node manager's handle is the container's process id on its host."""
        return self.handle or ""

    def alive(self) -> bool:
        """Its token is seen, or it was started a moment ago and has not declared it yet."""
        if self.handle is None:
            return False
        if self.watch.present(self.node, self.handle):
            self._seen = True
            return True
        lapsed = self.watch.lapsed(self.node, self.handle)
        if lapsed is not None:
            return lapsed < LAPSE_GRACE
        return not self._seen and time.monotonic() - self._started < self.START_GRACE

    def status(self, timeout: float = 1.0) -> ContainerStatus | None:
        """What its node manager says of it; None when the node manager does not answer."""
        try:
            return protocol.ask(self.session, keys.node_manager(self.node, "status"),
                                ContainerStatus,
                                request=ContainerHandle(handle=self.handle or ""),
                                timeout=timeout)
        except AdminError:
            return None

    def exit_code(self) -> int | None:
        status = self.status()
        return None if status is None else status.exit_code

    def stop(self, grace: float = 5.0) -> None:
        if self.handle is None:
            return
        with contextlib.suppress(AdminError):
            protocol.ask(self.session, keys.node_manager(self.node, "stop"), Ack,
                         request=ContainerHandle(handle=self.handle, grace=grace),
                         timeout=grace + 5.0)
