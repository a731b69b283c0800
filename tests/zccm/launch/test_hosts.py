"""How a launcher tells a container that comes up slowly from one that is stuck: its
phases on stdout and the CPU time of its main thread (zccm/launch/hosts.py)."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

from tests.conftest import wait_for
from zccm.launch.hosts import LocalHost, main_thread_cpu
from zccm.wire.protocol import ContainerPhase


def _host(script: str) -> LocalHost:
    """A LocalHost over a stand-in process that runs ``script`` instead of a container."""
    host = LocalHost("robot", lambda line: None)
    host.process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True)
    return host


def test_a_busy_process_makes_progress_and_a_sleeping_one_does_not() -> None:
    busy = _host("while True: pass")
    asleep = _host("import time; time.sleep(60)")
    try:
        time.sleep(1.5)
        for _ in range(5):  # looked at now and then, as the launcher does
            busy.idle(), asleep.idle()
            time.sleep(0.3)
        assert busy.idle() < 0.5
        assert asleep.idle() > 1.0
        assert main_thread_cpu(asleep.process.pid) is not None  # type: ignore[union-attr]
    finally:
        for host in (busy, asleep):
            host.stop(grace=0.5)
    assert busy.exit_code() is not None and asleep.exit_code() is not None


def test_phases_on_stdout_are_progress_and_are_reported() -> None:
    line = ContainerPhase(phase="connecting to the domain").encode()[0].decode()
    lines: list[str] = []
    host = LocalHost("robot", lines.append)
    host.process = subprocess.Popen(
        [sys.executable, "-c", f"import time; print({line!r}, flush=True); print('hello', "
                               "flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    threading.Thread(target=host._forward, daemon=True).start()
    try:
        wait_for(lambda: host.phase == "connecting to the domain", timeout=30)
        status = host.status()
        assert status.alive and status.phase == "connecting to the domain"
        wait_for(lambda: lines, timeout=30)
        assert lines == ["[robot] hello"]  # a phase is not a log line
    finally:
        host.stop(grace=0.5)


def test_a_stop_of_a_process_that_ignores_sigterm_ends_with_sigkill() -> None:
    host = _host("import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
                 "print('ready', flush=True); time.sleep(60)")
    assert host.process is not None and host.process.stdout is not None
    assert host.process.stdout.readline().strip() == "ready"
    started = time.monotonic()
    host.stop(grace=0.5)
    assert host.exit_code() == -9 and time.monotonic() - started < 10
