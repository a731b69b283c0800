"""Test hosts in network namespaces: a lab network on one machine, made and removed by a test.

Every host is a namespace with one interface ``eth0`` on the lab's subnet (10.77.0.0/24),
plugged into a bridge in a hub namespace; nothing touches the machine's own network. A host
may sit behind the user-space link emulator (tools/linkemu.py), which then runs in a
namespace of its own between the host and the bridge, so delay, jitter and outages apply to
every frame the host sends or receives. ``cut`` and ``restore`` take a host's cable out of the
bridge and put it back.

    with Lab() as lab:
        robot = lab.host("robot", emulated=True)
        station = lab.host("station")
        lab.start("robot", "zccm", "node", "robot", "--domain", ...)
        lab.link("robot").command("delay 30 10")

Every process started through the lab is ended, and every namespace removed, on ``close``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO, Any

SUBNET = "10.77.0"
LINKEMU = Path(__file__).resolve().parent / "linkemu.py"


class LabError(RuntimeError):
    pass


def can_make_namespaces() -> str:
    """Empty when network namespaces can be made here, else why not."""
    if shutil.which("ip") is None:
        return "the 'ip' command (iproute2) is not installed"
    if os.geteuid() != 0:
        return "making network namespaces needs root"
    probe = f"zlprobe{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"cannot make a network namespace: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return ""


def _ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise LabError(f"ip {' '.join(args)}: {done.stderr.strip()}")


class LinkControl:
    """The emulator in front of one host, driven through its stdin."""

    def __init__(self, process: subprocess.Popen[str]) -> None:
        self.process = process
        assert process.stdout is not None
        if process.stdout.readline().strip() != "ready":
            why = process.stderr.read() if process.stderr else ""
            raise LabError(f"link emulator did not start: {why}")

    def command(self, line: str) -> str:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()
        return self.process.stdout.readline().strip()


class Lab:
    def __init__(self, tag: str | None = None) -> None:
        self.tag = tag or f"{os.getpid() % 100000}"
        self.hub = self._ns("hub")
        self.hosts: dict[str, str] = {}  # host -> address
        self._index: dict[str, int] = {}
        self._links: dict[str, LinkControl] = {}
        self._namespaces: list[str] = []
        self.processes: list[subprocess.Popen[str]] = []
        self._make_namespace(self.hub)
        _ip("-n", self.hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.hub, "link", "set", "br0", "up")

    def _ns(self, name: str) -> str:
        return f"zl{self.tag}-{name}"

    def _make_namespace(self, ns: str) -> None:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        _ip("netns", "add", ns)
        self._namespaces.append(ns)
        _ip("-n", ns, "link", "set", "lo", "up")

    def host(self, name: str, emulated: bool = False) -> str:
        """Make host ``name`` on the lab network; returns its address."""
        index = len(self.hosts) + 2
        ns, address = self._ns(name), f"{SUBNET}.{index}"
        self._make_namespace(ns)
        port = f"p{self.tag}{index}"[-15:]  # the host's cable, as the bridge sees it
        if emulated:
            emu = self._ns(f"{name}-link")
            self._make_namespace(emu)
            _ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", "side_host",
                "netns", emu)
            _ip("link", "add", port, "netns", self.hub, "type", "veth", "peer", "name", "side_lab",
                "netns", emu)
            for side in ("side_host", "side_lab"):
                _ip("-n", emu, "link", "set", "dev", side, "up")
        else:
            _ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port,
                "netns", self.hub)
        _ip("-n", self.hub, "link", "set", port, "master", "br0")
        _ip("-n", self.hub, "link", "set", port, "up")
        _ip("-n", ns, "addr", "add", f"{address}/24", "dev", "eth0")
        _ip("-n", ns, "link", "set", "eth0", "up")
        self.hosts[name] = address
        self._index[name] = index
        if emulated:
            emulator = [sys.executable, str(LINKEMU), "side_host", "side_lab"]
            process = self._popen(self._ns(f"{name}-link"), emulator, stdin=True)
            self._links[name] = LinkControl(process)
        return address

    def link(self, name: str) -> LinkControl:
        return self._links[name]

    def _port(self, name: str) -> str:
        return f"p{self.tag}{self._index[name]}"[-15:]

    def cut(self, name: str) -> None:
        """Take the host's cable out: its frames go nowhere until ``restore``."""
        _ip("-n", self.hub, "link", "set", self._port(name), "down")

    def restore(self, name: str) -> None:
        _ip("-n", self.hub, "link", "set", self._port(name), "up")

    def wait_reachable(self, name: str, other: str, timeout: float = 10.0) -> None:
        """Until ``name`` hears ``other`` answer a TCP connect (a refusal counts: it came back)."""
        probe = ("import socket,sys\ntry: socket.create_connection((sys.argv[1], 9), 1)\n"
                 "except ConnectionRefusedError: pass\nexcept OSError: sys.exit(1)")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            done = subprocess.run(["ip", "netns", "exec", self._ns(name), sys.executable, "-c",
                                   probe, self.hosts[other]], capture_output=True)
            if done.returncode == 0:
                return
        raise LabError(f"{name} cannot reach {other}")

    def _popen(self, ns: str, argv: list[str], stdin: bool = False, env: dict[str, str] | None
               = None, stdout: IO[Any] | int | None = subprocess.PIPE,
               stderr: IO[Any] | int | None = subprocess.PIPE,
               cwd: Path | None = None) -> subprocess.Popen[str]:
        process = subprocess.Popen(["ip", "netns", "exec", ns, *argv], text=True,
                                   stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                                   stdout=stdout, stderr=stderr, env=env, cwd=cwd,
                                   start_new_session=True)
        self.processes.append(process)
        return process

    def start(self, host: str, argv: list[str], env: dict[str, str] | None = None,
              **streams: Any) -> subprocess.Popen[str]:
        """Start ``argv`` on ``host``, in its own process group, ended on ``close``."""
        return self._popen(self._ns(host), argv, env=env, **streams)

    def pids(self, host: str) -> list[int]:
        """Every process running in ``host``'s namespace."""
        found = subprocess.run(["ip", "netns", "pids", self._ns(host)], capture_output=True,
                               text=True)
        return [int(pid) for pid in found.stdout.split()]

    def run(self, host: str, argv: list[str], timeout: float = 60.0,
            env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
        process = self.start(host, argv, env=env)
        try:
            out, err = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill(process, signal.SIGKILL)
            out, err = process.communicate()
            raise LabError(f"{' '.join(argv)} on {host} timed out\n{out}\n{err}") from None
        return subprocess.CompletedProcess(process.args, process.returncode, out, err)

    def kill(self, process: subprocess.Popen[str]) -> None:
        """End a process at once, as a crash or a power cut would."""
        _kill(process, signal.SIGKILL)
        process.wait(5)

    def close(self) -> None:
        for process in reversed(self.processes):
            if process.poll() is None:
                _kill(process, signal.SIGTERM)
                try:
                    process.wait(5)
                except subprocess.TimeoutExpired:
                    _kill(process, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired, ValueError, OSError):
                process.communicate(timeout=5)
        for ns in reversed(self._namespaces):
            _kill_namespace(ns)
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)

    def __enter__(self) -> Lab:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


def _kill(process: subprocess.Popen[str], sig: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, sig)


def _kill_namespace(ns: str) -> None:
    """Whatever still runs in the namespace (a container a node manager started) ends too."""
    found = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True)
    for pid in found.stdout.split():
        with contextlib.suppress(ProcessLookupError, ValueError):
            os.kill(int(pid), signal.SIGKILL)
