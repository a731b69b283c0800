"""Where a node's container runs: a child process here, or one a node manager started."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable

import zenoh

from . import keys, protocol
from .errors import AdminError
from .protocol import Ack, Assignment, ContainerHandle, ContainerStatus

LineSink = Callable[[str], None]


def container_command() -> list[str]:
    return [sys.executable, "-m", "zccm", "container"]


class LocalHost:
    """A container process started and owned by this process."""

    def __init__(self, node: str, on_line: LineSink) -> None:
        self.node = node
        self.on_line = on_line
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
        return self.process is not None and self.process.poll() is None

    def exit_code(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def stop(self, grace: float = 5.0) -> None:
        if self.process is None or self.process.poll() is not None:
            return
        self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(grace)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


class RemoteHost:
    """A container started by the node manager of ``node``, reached over Zenoh."""

    def __init__(self, session: zenoh.Session, node: str) -> None:
        self.session = session
        self.node = node
        self.handle: str | None = None

    @staticmethod
    def available(session: zenoh.Session, node: str) -> bool:
        replies = session.liveliness().get(keys.node_alive(node), timeout=0.5)
        return any(reply.ok is not None for reply in replies)

    def start(self, assignment: Assignment) -> None:
        self.handle = protocol.ask(self.session, keys.node_manager(self.node, "start"),
                                   ContainerHandle, assignment, timeout=10.0).handle

    @property
    def pid(self) -> str:
        """The node manager's handle is the container's process id on its host."""
        return self.handle or ""

    def alive(self) -> bool:
        if self.handle is None:
            return False
        try:
            status = protocol.ask(self.session, keys.node_manager(self.node, "status"),
                                  ContainerStatus, ContainerHandle(handle=self.handle),
                                  timeout=2.0)
        except AdminError:
            return False
        return status.alive

    def exit_code(self) -> int | None:
        return None

    def stop(self, grace: float = 5.0) -> None:
        if self.handle is None:
            return
        with contextlib.suppress(AdminError):
            protocol.ask(self.session, keys.node_manager(self.node, "stop"), Ack,
                         ContainerHandle(handle=self.handle, grace=grace), timeout=grace + 5.0)
