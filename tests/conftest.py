"""Shared fixtures: an isolated Zenoh domain per test, and processes that always end."""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from zccm.deploy.domain import Domain, join, load_domain, open_session
from zccm.deploy.plan import Plan
from zccm.model.lifecycle import Transition
from zccm.runtime.container import Container
from zccm.wire.admin import infos, live_instances
from zccm.wire.protocol import InstanceInfo

ROOT = Path(__file__).resolve().parent.parent
PLANS = Path(__file__).resolve().parent / "plans"
ZCCM = [sys.executable, "-m", "zccm"]
sys.path.insert(0, str(PLANS))


# Ports for tests come from below the kernel's ephemeral range (32768 and up), a block of its own
# for each xdist worker. A port the kernel hands out for bind(0) can be taken again, between the
# test's probe and its listen, as the source port of any process's outgoing connection: a launch
# in CI once failed on "Address already in use" that way.
PORT_BLOCK = 1000
PORT_BASE = 20000
PORT_BLOCKS = 12
_offsets = itertools.count(random.randrange(PORT_BLOCK))  # a random start: two suites apart


def free_port() -> int:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw")
    block = PORT_BASE + (int(worker) if worker.isdigit() else 0) % PORT_BLOCKS * PORT_BLOCK
    for _ in range(PORT_BLOCK):
        port = block + next(_offsets) % PORT_BLOCK
        with socket.socket() as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port
    raise RuntimeError(f"no free port in {block}..{block + PORT_BLOCK - 1}")


class Processes:
    """Starts zccm commands in their own process group and ends every one of them."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.started: list[subprocess.Popen[str]] = []
        self.nice = 0  # the scheduling priority of what it starts (negative: raised)

    def start(self, *args: str, cwd: Path = ROOT) -> subprocess.Popen[str]:
        prefix = ["nice", "-n", str(self.nice)] if self.nice else []
        process = subprocess.Popen([*prefix, *ZCCM, *args], cwd=cwd, env=self.env, text=True,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   start_new_session=True)
        self.started.append(process)
        return process

    def run(self, *args: str, timeout: float = 60.0,
            cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
        process = self.start(*args, cwd=cwd)
        try:
            out, err = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self._kill(process)
            out, err = process.communicate()
            raise AssertionError(f"zccm {' '.join(args)} timed out\n{out}\n{err}") from None
        return subprocess.CompletedProcess(process.args, process.returncode, out, err)

    def active(self, domain: Path | str | None = None) -> int:
        """How many live instances are active, as `zccm list` says, but asked from this
        process: a wait that looks again and again starts no interpreter each time."""
        before = os.environ.get("ZCCM_PORT")
        os.environ["ZCCM_PORT"] = self.env["ZCCM_PORT"]
        try:
            chosen = load_domain(domain)
            session = open_session(chosen, hub=False)
            try:
                join(session, chosen)
                found = infos(session, live_instances(session))
            finally:
                session.close()
        finally:
            if before is None:
                del os.environ["ZCCM_PORT"]
            else:
                os.environ["ZCCM_PORT"] = before
        return sum(isinstance(i, InstanceInfo) and i.state == "active" for i in found.values())

    def _kill(self, process: subprocess.Popen[str]) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)

    def close(self) -> None:
        for process in self.started:
            if process.poll() is None:
                try:
                    os.killpg(process.pid, signal.SIGTERM)
                    process.wait(5)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    pass
            self._kill(process)
            with contextlib.suppress(subprocess.TimeoutExpired, ValueError):
                process.communicate(timeout=5)


def processes_with_env(key: str, value: str) -> list[int]:
    """PIDs of live processes whose environment has key=value (so none is left behind)."""
    found = []
    marker = f"{key}={value}".encode()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if marker in (entry / "environ").read_bytes().split(b"\0"):
                status = (entry / "status").read_text()
                if "State:\tZ" not in status:
                    found.append(int(entry.name))
        except OSError:
            continue
    return found


LAUNCHING = {"procs", "lab"}  # the fixtures of tests that start processes


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """What runs where under `make test` (xdist's loadgroup): the whole experiments one
    after another on one worker, and so the tests on a wall-clock robot link (their own
    ``firmware`` group) on another, each beside at most one experiment; then the tests
    that start processes, then the ones in process, so that short tests end the run and
    fill the time the long ones take. Five experiments at once on two cores starved the
    firmware tests, whose simulator and driver keep real time."""
    def rank(item: pytest.Item) -> int:
        if item.get_closest_marker("slow") is not None:
            return 0
        return 1 if LAUNCHING & set(getattr(item, "fixturenames", ())) else 2

    for item in items:
        if item.get_closest_marker("slow") and not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group("experiments"))
    items.sort(key=rank)


@pytest.fixture
def domain_port() -> int:
    return free_port()


@pytest.fixture
def procs(domain_port: int) -> Iterator[Processes]:
    env = dict(os.environ, ZCCM_PORT=str(domain_port), PYTHONUNBUFFERED="1")
    helper = Processes(env)
    yield helper
    helper.close()
    deadline = time.monotonic() + 5
    while processes_with_env("ZCCM_PORT", str(domain_port)) and time.monotonic() < deadline:
        time.sleep(0.1)
    for pid in processes_with_env("ZCCM_PORT", str(domain_port)):
        os.kill(pid, signal.SIGKILL)


class InProcess:
    """`zccm ARGS` run in the test's own process on the test's domain port: a tool's whole
    path (arguments, session, output, exit code) without an interpreter's start, which on
    a busy 2-core machine costs a few seconds each."""

    def __init__(self, capsys: pytest.CaptureFixture[str]) -> None:
        self.capsys = capsys

    def run(self, *args: str) -> subprocess.CompletedProcess[str]:
        from zccm.cli.main import main

        self.capsys.readouterr()
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code if isinstance(exc.code, int) else 2
        out, err = self.capsys.readouterr()
        return subprocess.CompletedProcess(["zccm", *args], code, out, err)


@pytest.fixture
def here(domain_port: int, monkeypatch: pytest.MonkeyPatch,
         capsys: pytest.CaptureFixture[str]) -> InProcess:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    return InProcess(capsys)


@pytest.fixture
def cpu_load() -> Iterator[None]:
    """Two processes spinning on the CPU beside the test, as other jobs share a 2-core CI
    machine."""
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(2)]
    yield
    for spinner in spinners:
        spinner.kill()
        spinner.wait()


def read_launch(out: Path, name: str = "launch.json") -> dict:
    return json.loads((out / name).read_text())


def wait_for(predicate, timeout: float = 60.0, poll: float = 0.1, describe=None):
    """A generous limit against a hang, never the measure of a behaviour. ``describe``
    says, when the limit is reached, what was there instead."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError("condition not met in time"
                         + (f": {describe()}" if describe is not None else ""))


@pytest.fixture
def session(domain_port: int, monkeypatch: pytest.MonkeyPatch) -> Iterator[zenoh.Session]:
    """One Zenoh session on the test's own port: for the units that talk to themselves."""
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    opened = open_session(Domain())
    yield opened
    opened.close()


@pytest.fixture
def sessions(domain_port: int, monkeypatch: pytest.MonkeyPatch
             ) -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    """Two Zenoh sessions of one host over loopback, as two containers' processes have: the
    second finds the port taken and connects to the first."""
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    first = open_session(Domain())
    second = open_session(Domain())
    yield first, second
    second.close()
    first.close()


@contextlib.contextmanager
def two_nodes(sessions: tuple[zenoh.Session, zenoh.Session], plan: Plan, nodes: tuple[str, str],
              out: Path, domain: Domain, sink_keys: list[str]
              ) -> Iterator[tuple[Container, Container]]:
    """The containers of a plan's two nodes on the two sessions, every instance active (the
    second node's first), once the first session sees a subscriber of each key; both shut
    down on leaving, also when the test fails."""
    containers: list[Container] = []
    try:
        for session, node in zip(sessions, nodes, strict=True):
            containers.append(Container(session, plan.part(node), out, domain=domain))
        for container in reversed(containers):
            for runtime in container.runtimes.values():
                runtime.transition(Transition.CONFIGURE)
                runtime.transition(Transition.ACTIVATE)
        for key in sink_keys:
            probe = sessions[0].declare_publisher(key)
            wait_for(lambda p=probe: p.matching_status.matching)
            probe.undeclare()
        yield containers[0], containers[1]
    finally:
        for container in reversed(containers):
            container.shutdown()
