"""Where a node's container runs: a child process here, or one a node manager started.

A container is alive while its liveliness token is seen (``ContainerWatch``), and one here
also while its process runs: the token goes when the container ends, or when Zenoh's session
lease runs out with no word from it (its host cut off, or the process stopped or hung). An
outage shorter than the lease is not seen at all; a request that times out says nothing about
life. A token that went is given ``LAPSE_GRACE`` before the container counts as gone, so that
one ending on its own is seen ended, not stalled.

Before its token, a container shows its progress: the phases it writes on stdout
(``ContainerPhase``: importing the plan's components, connecting, creating its instances,
ready) and the CPU time its main thread uses, where imports and set-up run. However loaded
the machine, a container coming up does one or the other; one that does neither for the
domain's stuck time (``Domain.stuck_after``) is stuck, and is named with the phase it
stuck in.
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
from pathlib import Path

import zenoh

from zccm.errors import AdminError, DecodeError
from zccm.launch.claims import holder_of_claim
from zccm.wire import keys, protocol
from zccm.wire.protocol import (
    Ack,
    Assignment,
    ContainerHandle,
    ContainerPhase,
    ContainerStatus,
    NodeRuns,
)

LineSink = Callable[[str], None]
LAPSE_GRACE = 2.0  # s
STOP_LIMIT = 60.0  # s a container that keeps busy is given to end after SIGTERM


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
        self.phase = "starting Python"
        self._progress_at = time.monotonic()
        self._cpu: int | None = None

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
            if line.startswith('{"phase"'):
                with contextlib.suppress(DecodeError):  # else a line like any other
                    self.phase = ContainerPhase.decode(line.encode()).phase
                    self._progress_at = time.monotonic()
                    continue
            if line:
                self.on_line(f"[{self.node}] {line}")

    def idle(self) -> float:
        """Seconds since the container last showed progress: a new phase, or CPU time
        used by its main thread."""
        cpu = None if self.process is None else main_thread_cpu(self.process.pid)
        if cpu is not None and cpu != self._cpu:
            self._cpu, self._progress_at = cpu, time.monotonic()
        return time.monotonic() - self._progress_at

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

    def silent_for(self) -> float | None:
        """Seconds since its token went (None: it is there, or was never seen)."""
        return None if self.watch is None else self.watch.lapsed(self.node, self.pid)

    def exit_code(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def status(self, timeout: float = 1.0) -> ContainerStatus:
        """A child process always has one: it cannot be out of reach."""
        return ContainerStatus(alive=self.running(), exit_code=self.exit_code(),
                               phase=self.phase, idle=round(self.idle(), 3))

    def adopted_by(self, status: ContainerStatus | None) -> str:
        """A child process is this launcher's own: nobody adopts it."""
        return ""

    def stop(self, grace: float = 5.0) -> None:
        """SIGTERM, then SIGKILL once it made no progress (CPU time) for ``grace``, or
        after ``STOP_LIMIT`` at most: a loaded machine slows an orderly end, never stops it."""
        if self.process is None or self.process.poll() is not None:
            return
        self.process.send_signal(signal.SIGTERM)
        self._progress_at = started = time.monotonic()
        while self.process.poll() is None:
            if self.idle() > grace or time.monotonic() - started > STOP_LIMIT:
                self.process.kill()
                break
            time.sleep(0.02)
        self.process.wait()


def main_thread_cpu(pid: int) -> int | None:
    """Clock ticks of CPU time used by the main thread of ``pid``; None where /proc does
    not say (not Linux, or the process is gone)."""
    try:
        stat = Path(f"/proc/{pid}/task/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rpartition(")")[2].split()
    return int(fields[11]) + int(fields[12])  # utime, stime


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

    def __init__(self, session: zenoh.Session, node: str, watch: ContainerWatch) -> None:
        self.session = session
        self.node = node
        self.watch = watch
        self.handle: str | None = None
        self.claim: str | None = None  # the launcher's claim it is held by
        self._seen = False

    @staticmethod
    def answers(session: zenoh.Session, node: str, *, timeout: float) -> bool:
        """Whether a node manager of ``node`` is alive now (the reply set ends as soon as
        everyone in reach answered; ``timeout`` bounds one that never ends)."""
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

    def start(self, assignment: Assignment, limit: float = 60.0) -> None:
        """Asked of its node manager, for as long as that is alive (up to ``limit``)."""
        self.claim = assignment.launcher
        self.handle = protocol.ask(
            self.session, keys.node_manager(self.node, "start"), ContainerHandle,
            request=assignment, timeout=limit,
            alive=lambda: RemoteHost.answers(self.session, self.node, timeout=limit)).handle

    @staticmethod
    def runs(session: zenoh.Session, node: str, timeout: float) -> NodeRuns:
        """What the node manager of ``node`` runs, and what it ended lately."""
        return protocol.ask(session, keys.node_manager(node, "runs"), NodeRuns,
                            timeout=timeout)

    def adopt(self, handle: str, claim: str, timeout: float) -> None:
        """Hold the running container ``handle`` by ``claim`` from now on."""
        protocol.ask(self.session, keys.node_manager(self.node, "adopt"), Ack,
                     request=ContainerHandle(handle=handle, launcher=claim), timeout=timeout)
        self.handle, self.claim = handle, claim

    @property
    def pid(self) -> str:
        """The node manager's handle is the container's process id on its host."""
        return self.handle or ""

    def alive(self) -> bool:
        """Its token is seen, or it has not declared it yet (coming up: the launcher
        follows its progress until it does)."""
        if self.handle is None:
            return False
        if self.watch.present(self.node, self.handle):
            self._seen = True
            return True
        lapsed = self.watch.lapsed(self.node, self.handle)
        if lapsed is not None:
            return lapsed < LAPSE_GRACE
        return not self._seen

    def silent_for(self) -> float | None:
        """Seconds since its token went (None: it is there, or was never seen)."""
        return None if self.handle is None else self.watch.lapsed(self.node, self.handle)

    def status(self, timeout: float = 1.0) -> ContainerStatus | None:
        """What its node manager says of it; None when the node manager does not answer."""
        try:
            return protocol.ask(self.session, keys.node_manager(self.node, "status"),
                                ContainerStatus,
                                request=ContainerHandle(handle=self.handle or "",
                                                        launcher=self.claim),
                                timeout=timeout)
        except AdminError:
            return None

    def adopted_by(self, status: ContainerStatus | None) -> str:
        """Who holds it now, by its node manager's ``status``, if another launcher adopted
        it (its run, if that one ended it since); empty while it is this launcher's."""
        if status is None or status.launcher is None or status.launcher == self.claim:
            return ""
        return str(holder_of_claim(keys.parse_launch_claim(status.launcher)[1]))

    def exit_code(self) -> int | None:
        status = self.status()
        return None if status is None else status.exit_code

    def stop(self, grace: float = 5.0) -> None:
        if self.handle is None:
            return
        with contextlib.suppress(AdminError):
            protocol.ask(self.session, keys.node_manager(self.node, "stop"), Ack,
                         request=ContainerHandle(handle=self.handle, grace=grace,
                                                 launcher=self.claim),
                         timeout=grace + 5.0)
