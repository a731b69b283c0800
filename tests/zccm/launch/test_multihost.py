"""Faults across real hosts: test hosts in network namespaces on a lab bridge (tools/netlab.py),
node managers on robot and station, the launcher on an operator host."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

import pytest

from tests.conftest import PLANS, ROOT, ZCCM

sys.path.insert(0, str(ROOT / "tools"))
from netlab import Lab, can_make_namespaces

WHY_NOT = can_make_namespaces()
pytestmark = pytest.mark.skipif(bool(WHY_NOT), reason=f"needs network namespaces: {WHY_NOT}")
DEPLOYMENTS = ROOT / "deployments"


class Lines:
    """What a process writes on stderr, with the time each line arrived, read as it comes."""

    def __init__(self, process: subprocess.Popen[str]) -> None:
        self.process = process
        self.lines: list[tuple[float, str]] = []
        self._changed = threading.Condition()
        threading.Thread(target=self._read, args=(process.stderr,), daemon=True).start()

    def _read(self, stream: IO[str] | None) -> None:
        assert stream is not None
        for line in stream:
            with self._changed:
                self.lines.append((time.monotonic(), line.rstrip()))
                self._changed.notify_all()

    def wait(self, text: str, timeout: float) -> float:
        """When the first line with ``text`` arrived, waiting for it up to ``timeout``."""
        return self.wait_until(lambda line: text in line, f"with {text!r}", timeout)

    def wait_until(self, matches: Callable[[str], bool], what: str, timeout: float) -> float:
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                for when, line in self.lines:
                    if matches(line):
                        return when
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no line {what} in {timeout} s:\n{self.text}")
                self._changed.wait(left)

    @property
    def text(self) -> str:
        return "\n".join(line for _, line in self.lines)


class Hosts:
    """The plan's nodes, each a host with its node manager (robot and station unless told),
    and an operator host for the launcher."""

    def __init__(self, lab: Lab, folder: Path, lease: float = 10.0,
                 emulated: tuple[str, ...] = (), grace: float | None = None,
                 routers: int = 0, nodes: tuple[str, ...] = ("robot", "station")) -> None:
        """``routers``: that many router hosts (router1, ...), every other host their
        client; else the nodes are peers, each connecting to those before it."""
        self.lab = lab
        self.folder = folder
        for host in (*nodes, "operator"):
            lab.host(host, emulated=host in emulated)
        self.domain = folder / "domain.yaml"
        common = f"""
lease: {lease}
operator_grace: {"null" if grace is None else grace}
insecure: true  # the test's own lab network
"""
        self.routers = {f"router{i + 1}": f"tcp/{lab.host(f'router{i + 1}')}:7447"
                        for i in range(routers)}
        if routers:
            listed = ", ".join(self.routers.values())
            self.domain.write_text(common + f"mode: client\nrouter: [{listed}]\n"
                                   "nodes: {" + ", ".join(f"{n}: {{}}" for n in nodes)
                                   + "}\n")
            self.router_lines = {name: self.start_router(name) for name in self.routers}
        else:
            entries = []
            for k, node in enumerate(nodes):
                before = ", ".join(f"tcp/{lab.hosts[n]}:7447" for n in nodes[:k])
                entries.append(f"  {node}: {{listen: [tcp/{lab.hosts[node]}:7447]"
                               + (f", connect: [{before}]" if before else "") + "}")
            self.domain.write_text(common + "nodes:\n" + "\n".join(entries) + "\n")
            for node in (*nodes[1:], "operator"):
                lab.wait_reachable(node, nodes[0])
        self.managers = {node: self.start(node, "node", node, "--domain", str(self.domain))
                         for node in nodes}
        for node, lines in self.managers.items():
            lines.wait(f"node manager '{node}' ready", timeout=20)

    def start(self, host: str, *args: str) -> Lines:
        return Lines(self.lab.start(host, [*ZCCM, *args], cwd=ROOT))

    def start_router(self, name: str) -> Lines:
        router = self.start(name, "router", "--domain", str(self.domain), "--listen",
                            self.routers[name])
        router.wait("router ready on", timeout=30)
        return router

    def launch(self, plan: Path, *args: str) -> tuple[Lines, Path]:
        out = self.folder / "out"
        return self.start("operator", "launch", str(plan), "--domain", str(self.domain),
                          "--out", str(out), *args), out

    def containers(self, host: str) -> list[int]:
        """Processes of ``host`` that are zccm containers."""
        found = []
        for pid in self.lab.pids(host):
            try:
                command = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"container" in command and b"zccm" in command:
                found.append(pid)
        return found


@pytest.fixture
def lab() -> Iterator[Lab]:
    with Lab() as made:
        yield made


def finished(lines: Lines, timeout: float) -> int:
    return lines.process.wait(timeout)


# on the robot's host, beside the clock's source: the newest tick, every 0.1 s of wall time
CLOCK_PROBE = """
import sys, threading, time
from zccm.deploy.domain import load_domain, open_session
from zccm.wire.protocol import ClockTick
session, latest = open_session(load_domain(sys.argv[1])), [0.0]
def tick(sample):
    latest[0] = ClockTick.decode(sample.payload.to_bytes()).t
session.declare_subscriber(f"zccm/{sys.argv[2]}/@clock", tick)
while True:
    print(f"clock {latest[0]:.3f}", file=sys.stderr, flush=True)
    time.sleep(0.1)
"""


def test_an_outage_shorter_than_the_lease_is_invisible(lab: Lab, tmp_path: Path) -> None:
    """On a lockstep clock across the two hosts (the H1 run through the same outage is in
    docs/results.md): the clock waits out the outage and nothing is lost or restarted."""
    hosts = Hosts(lab, tmp_path)
    launcher, out = hosts.launch(PLANS / "lockstep.yaml", "--duration", "14")
    launcher.wait("instances active", timeout=60)
    probe = Lines(lab.start("robot", [sys.executable, "-c", CLOCK_PROBE, str(hosts.domain),
                                      "lockstep"]))
    time.sleep(3.0)
    cut = time.monotonic()
    lab.cut("robot")
    time.sleep(4.0)
    restored = time.monotonic()
    lab.restore("robot")
    assert finished(launcher, timeout=120) == 0, launcher.text
    clock = [(when, float(line.split()[1])) for when, line in probe.lines
             if line.startswith("clock ")]
    during = [t for when, t in clock if cut + 0.5 <= when <= restored]
    after = [t for when, t in clock if when > restored]
    # the source waits for the station's container: sim time stands still (unpaced, it
    # would have run on), then goes on once the link is back
    assert during and max(during) - min(during) <= 0.1, during
    assert after and max(after) > max(during) + 1.0, (during[-1], after[-1])
    moved = next(when for when, t in clock if when > restored and t > max(during) + 0.01)
    print(f"sim time stood at {max(during):.2f} s for the outage and moved on "
          f"{moved - restored:.1f} s after the link came back")
    report = json.loads((out / "launch.json").read_text())
    assert "unreachable" not in launcher.text and "ended" not in launcher.text
    assert all(i["restarts"] == 0 and not i["error"] for i in report["instances"].values())
    sent = report["instances"]["ticker"]["counters"]["sent"]
    received = report["instances"]["straggler"]["counters"]["received"]
    assert sent > 100 and received >= sent - 10, (sent, received)  # at most the lead behind


def test_a_lost_host_is_named_the_run_fails_fast_and_nothing_is_left(lab: Lab,
                                                                      tmp_path: Path) -> None:
    lease = 3.0
    hosts = Hosts(lab, tmp_path, lease=lease)
    launcher, out = hosts.launch(DEPLOYMENTS / "thesis_h1.yaml")
    launcher.wait("instances active", timeout=60)
    time.sleep(2.0)
    cut = time.monotonic()
    lab.cut("robot")
    named = launcher.wait("robot: unreachable", timeout=30)
    # the lease, the token's 2 s, and while the station's answers stall with the robot's
    # link (docs/results.md, "Across hosts") up to the supervisor's LINGER
    assert named - cut <= lease + 2.0 + 12.0 + 1.0, launcher.text
    print(f"robot named {named - cut:.2f} s after the cut")
    assert finished(launcher, timeout=60) == 1, launcher.text
    assert (out / "launch.json").exists(), launcher.text
    report = json.loads((out / "launch.json").read_text())
    assert report["exit_code"] == 1 and "robot unreachable" in report["reason"], report
    # the robot host, alone: its node manager stops the orphaned container
    hosts.managers["robot"].wait("its launcher has been gone", timeout=4 * lease + 15)
    deadline = time.monotonic() + 10
    while hosts.containers("robot") and time.monotonic() < deadline:
        time.sleep(0.2)
    assert hosts.containers("robot") == []
    lab.restore("robot")
    assert hosts.containers("station") == []


def test_a_node_placed_on_a_host_without_its_node_manager_is_never_started_here(
        lab: Lab, tmp_path: Path) -> None:
    hosts = Hosts(lab, tmp_path, lease=3.0)
    hosts.managers["robot"].process.terminate()
    hosts.managers["robot"].process.wait(10)
    launcher, _ = hosts.launch(PLANS / "adopt.yaml", "--duration", "10")
    assert finished(launcher, timeout=60) == 1, launcher.text
    launcher.wait("node robot: no node manager answered within 3 s, and its address "
                  f"(tcp/{lab.hosts['robot']}:7447) is not on this machine", timeout=1)
    assert "Cannot assign requested address" not in launcher.text
    assert hosts.containers("operator") == [] and hosts.containers("station") == []


def test_a_host_back_after_the_lease_has_its_container_adopted(lab: Lab,
                                                               tmp_path: Path) -> None:
    hosts = Hosts(lab, tmp_path, lease=3.0, grace=30.0)  # kept through the verdict
    launcher, out = hosts.launch(PLANS / "adopt.yaml", "--duration", "35")
    launcher.wait("instances active", timeout=60)
    time.sleep(1.0)
    lab.cut("robot")
    launcher.wait("robot: unreachable", timeout=30)
    lab.restore("robot")
    launcher.wait("its container is adopted back (talker active)", timeout=20)
    assert finished(launcher, timeout=60) == 0, launcher.text
    report = json.loads((out / "launch.json").read_text())
    talker, listener = report["instances"]["talker"], report["instances"]["listener"]
    assert talker["state"] == "active" and talker["restarts"] == 1
    assert talker["counters"]["sent"] > 20 * 15  # it went on talking after the outage
    assert listener["counters"]["received"] > 20 * 10
    assert hosts.containers("robot") == [] and hosts.containers("station") == []


def test_the_operators_host_cut_off_is_named_and_its_run_taken_back(lab: Lab,
                                                                   tmp_path: Path) -> None:
    """Cut off, the launcher hears no host: it blames none of them and loses nothing; the
    nodes keep the run, its simulated time waiting for the launcher, and it is taken back,
    untouched, once the link returns."""
    lease = 3.0
    hosts = Hosts(lab, tmp_path, lease=lease, grace=30.0)
    launcher, out = hosts.launch(PLANS / "lockstep.yaml", "--duration", "30")
    launcher.wait("simulated time runs", timeout=60)
    time.sleep(1.0)
    cut = time.monotonic()
    lab.cut("operator")
    named = launcher.wait("no host of the domain answers (robot, station): it is this host "
                          "that is cut off", timeout=30)
    # once its session has no link left: at the lease, or up to 10 s later, for as long as
    # Zenoh keeps a dead link (docs/results.md, "Across hosts")
    assert named - cut <= lease + 12.0, "\n".join(f"{w - cut:.2f} {t[:150]}"
                                                for w, t in launcher.lines)
    print(f"named {named - cut:.2f} s after the cut")
    lab.restore("operator")
    launcher.wait("the domain answers again after", timeout=30)
    assert finished(launcher, timeout=60) == 0, launcher.text
    assert "unreachable" not in launcher.text and "lost" not in launcher.text, launcher.text
    report = json.loads((out / "launch.json").read_text())
    assert all(i["restarts"] == 0 and not i["error"] for i in report["instances"].values())
    robot = hosts.managers["robot"]
    assert "its launcher has been gone" not in robot.text
    held = robot.wait("no launcher of the run is seen: simulated time holds at", timeout=1)
    resumed = robot.wait("a launcher is seen again after", timeout=1)
    print(f"simulated time held from {held - cut:.1f} to {resumed - cut:.1f} s after the cut")
    assert hosts.containers("robot") == [] and hosts.containers("station") == []


def test_a_run_adopted_from_another_host_is_left_to_it_by_the_launcher_that_comes_back(
        lab: Lab, tmp_path: Path) -> None:
    """The operator's laptop cut off; `zccm launch --adopt` on another host takes the run
    over (its simulated time goes on), and the first launcher, back, leaves it alone."""
    lease = 3.0
    hosts = Hosts(lab, tmp_path, lease=lease, grace=60.0)
    lab.host("laptop")
    lab.wait_reachable("laptop", "robot")
    first, _ = hosts.launch(PLANS / "lockstep.yaml")
    first.wait("simulated time runs", timeout=60)  # cut before, it could not start the clock
    cut = time.monotonic()
    lab.cut("operator")
    adopt = [*ZCCM, "launch", str(PLANS / "lockstep.yaml"), "--adopt", "--domain",
             str(hosts.domain), "--out", str(tmp_path / "adopted"), "--duration", "25"]
    while True:  # refused while the nodes still see the first launcher's claim
        second = Lines(lab.start("laptop", adopt, cwd=ROOT))
        if finished_or_none(second, "adopted 2 instances on robot, station", timeout=60):
            break
        assert "has its launcher" in second.text, second.text
        assert "the run is left running" in second.text, second.text
        assert time.monotonic() - cut < lease + 12.0 + 10.0, second.text
    adopted = time.monotonic()
    print(f"adopted {adopted - cut:.1f} s after the cut")
    robot = hosts.managers["robot"]
    if "no launcher of the run is seen" in robot.text:  # simulated time held meanwhile
        robot.wait("a launcher is seen again after", timeout=10)
    time.sleep(2.0)
    lab.restore("operator")
    first.wait("the run was adopted while this host was cut off: node ", timeout=60)
    assert "container stopped" not in first.text, first.text
    assert finished(first, timeout=30) == 1, first.text
    assert finished(second, timeout=60) == 0, second.text  # ended by the adopter, in order
    report = json.loads((tmp_path / "adopted" / "launch.json").read_text())
    assert report["exit_code"] == 0
    assert all(not i["error"] for i in report["instances"].values()), report
    assert hosts.containers("robot") == [] and hosts.containers("station") == []
    assert "its launcher has been gone" not in robot.text


def finished_or_none(lines: Lines, text: str, timeout: float) -> bool:
    """Whether ``text`` came before the process ended."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in lines.text:
            return True
        if lines.process.poll() is not None:
            time.sleep(0.2)  # its last lines
            return text in lines.text
        time.sleep(0.1)
    raise AssertionError(f"neither {text!r} nor an end in {timeout} s:\n{lines.text}")


def test_clients_ride_out_a_router_killed_and_move_to_the_domains_other_router(
        lab: Lab, tmp_path: Path) -> None:
    """Two routers, every host a client: the first router killed mid-run, its clients go
    to the second; restarted, and the second killed, they go back. Nothing is lost or
    restarted, and the launch ends as without it."""
    hosts = Hosts(lab, tmp_path, lease=3.0, grace=30.0, routers=2)
    launcher, out = hosts.launch(PLANS / "lockstep.yaml", "--duration", "20")
    launcher.wait("instances active", timeout=60)
    time.sleep(2.0)
    for name in ("router1", "router2"):
        hosts.router_lines[name].process.kill()
        hosts.router_lines[name].process.wait()
        time.sleep(4.0)  # longer than the lease
        if name == "router1":
            hosts.router_lines[name] = hosts.start_router(name)
            time.sleep(2.0)
    assert finished(launcher, timeout=60) == 0, launcher.text
    for word in ("unreachable", "lost", "ended", "restarted", "error:"):
        assert word not in launcher.text, launcher.text
    report = json.loads((out / "launch.json").read_text())
    ticker, straggler = report["instances"]["ticker"], report["instances"]["straggler"]
    assert ticker["restarts"] == straggler["restarts"] == 0
    # what was in flight through a killed router is lost with it (Zenoh is reliable hop by
    # hop): a few ticks at most, 0 to 9 of about 5800 in this test
    sent, received = ticker["counters"]["sent"], straggler["counters"]["received"]
    assert sent - 50 <= received <= sent, (received, sent)
    print(f"received {received} of {sent}")
    assert hosts.containers("robot") == [] and hosts.containers("station") == []


def test_the_containers_of_a_launcher_that_died_are_stopped(lab: Lab, tmp_path: Path) -> None:
    hosts = Hosts(lab, tmp_path, lease=3.0)
    launcher, _ = hosts.launch(PLANS / "adopt.yaml")
    launcher.wait("instances active", timeout=60)
    assert hosts.containers("robot") and hosts.containers("station")
    killed = time.monotonic()
    lab.kill(launcher.process)
    for node in ("robot", "station"):
        hosts.managers[node].wait("its launcher has been gone", timeout=20)
    deadline = time.monotonic() + 10
    while (hosts.containers("robot") or hosts.containers("station")) and \
            time.monotonic() < deadline:
        time.sleep(0.2)
    assert hosts.containers("robot") == [] and hosts.containers("station") == []
    assert time.monotonic() - killed < 3 * 3.0 + 10  # the operator grace: three leases


def moved(seen: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    """The poses (arrival, x, y) that differ from the one before."""
    return [(when, x, y) for (when, x, y), (_, x0, y0) in zip(seen[1:], seen, strict=False)
            if abs(x - x0) + abs(y - y0) > 1e-9]


def test_the_robot_stops_within_its_watchdog_when_the_commander_host_is_cut(
        lab: Lab, tmp_path: Path) -> None:
    hosts = Hosts(lab, tmp_path)
    launcher, _ = hosts.launch(PLANS / "watchdog.yaml", "--duration", "30")
    launcher.wait("instances active", timeout=60)
    # a plain domain on a network, accepted knowingly: said at every start
    launcher.wait("warning: this domain is insecure (insecure: true): any host that reaches "
                  f"tcp/{lab.hosts['robot']}:7447", timeout=1)
    assert "this domain is insecure" in hosts.managers["robot"].text
    time.sleep(1.0)
    poses = lab.start("robot", [*ZCCM, "echo", "zccm/watchdog/pioneer/pose", "--domain",
                                str(hosts.domain)], cwd=ROOT, stdout=subprocess.PIPE,
                      stderr=subprocess.DEVNULL)
    seen: list[tuple[float, float, float]] = []  # (arrival, x, y) on the robot's host

    def read() -> None:
        assert poses.stdout is not None
        for line in poses.stdout:
            data = json.loads(line)["data"]
            seen.append((time.monotonic(), data["x"], data["y"]))

    threading.Thread(target=read, daemon=True).start()
    deadline = time.monotonic() + 20  # the echo's session joins at the machine's pace
    while not moved(seen) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert moved(seen), "the robot was not driven before the cut"
    time.sleep(0.5)
    cut = time.monotonic()
    lab.cut("station")
    stopped = hosts.managers["robot"].wait("stopped (watchdog)", timeout=10)
    assert stopped - cut <= 1.0 + 0.5  # the watchdog, and the pioneer's step
    time.sleep(1.5)
    lab.restore("station")
    moving = moved(seen)
    # the last pose that moved arrived within the watchdog and a step (and the delivery)
    last = moving[-1][0] - cut
    assert last <= 1.0 + 0.1 + 0.4, last
    assert seen[-1][0] - cut > last + 1.0  # and it was seen standing still after that
    print(f"the robot's last move arrived {last:.2f} s after the cut")


@pytest.mark.slow
def test_strangers_are_kept_out_and_the_run_next_to_them_is_untouched(lab: Lab,
                                                                      tmp_path: Path) -> None:
    """The H1 plan's own rules on mTLS: every stranger is refused, and the run beside them
    keeps its settings and ends without an error or a restart (the whole H1 run through
    the domain is in docs/results.md)."""
    from zccm.security.certs import issue

    lab.host("stranger")
    (tmp_path / "plain").mkdir()
    hosts = Hosts(lab, tmp_path / "plain")  # robot, station, operator, and their domain
    for lines in hosts.managers.values():
        lines.process.terminate()
        lines.process.wait(10)
    certs = tmp_path / "certs"
    done = subprocess.run([*ZCCM, "certs", str(DEPLOYMENTS / "thesis_h1.yaml"), "--domain",
                           str(hosts.domain), "--out", str(certs)], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    issue(certs, "intruder")  # the right authority, but not in the plan
    hosts.domain = certs / "domain.yaml"
    hosts.managers = {node: hosts.start(node, "node", node, "--domain", str(hosts.domain))
                      for node in ("robot", "station")}
    for node, lines in hosts.managers.items():
        lines.wait(f"node manager '{node}' ready", timeout=20)
    # at wall speed, so the run lives through the strangers' tries (unpaced it ends in ~20 s)
    launcher, out = hosts.launch(DEPLOYMENTS / "thesis_h1.yaml", "--set", "clock.rate=1")
    launcher.wait("instances active", timeout=60)
    no_certificate = certs / "no_certificate.yaml"
    no_certificate.write_text("insecure: true\n" + hosts.domain.read_text()
                              .replace("certificates: .", "")
                              .replace("enable_mtls: true", "enable_mtls: false"))

    def stranger(identity: str, domain: Path, *args: str) -> subprocess.CompletedProcess[str]:
        env = dict(os.environ, ZCCM_IDENTITY=identity)
        return lab.run("stranger", [*ZCCM, *args, "--domain", str(domain)], env=env,
                       timeout=60)

    drive = ("pub", "zccm/thesis-h1/pioneer/command", '{"stamp": 0, "u1": 1.0, "u2": 0.0}',
             "--type", "thesis.VelocityCommand")
    refusals = {
        "no certificate: list": stranger("operator", no_certificate, "list"),
        "intruder: drive": stranger("intruder", hosts.domain, *drive),
        "intruder: reconfigure": stranger("intruder", hosts.domain, "config", "set",
                                          "thesis-h1/sensor", "noise", "0.3"),
        "station: drive": stranger("station", hosts.domain, *drive),
        "station: reconfigure": stranger("station", hosts.domain, "config", "set",
                                         "thesis-h1/sensor", "noise", "0.3"),
        "station: read the wheel ticks": stranger("station", hosts.domain, "echo",
                                                  "zccm/thesis-h1/pioneer/ticks", "--count",
                                                  "1", "--timeout", "3"),
    }
    # the same reading as the operator works: the refusals are the rules, not a broken domain
    allowed = stranger("operator", hosts.domain, "echo", "zccm/thesis-h1/pioneer/ticks",
                       "--count", "1", "--timeout", "3")
    assert allowed.returncode == 0 and '"key"' in allowed.stdout, allowed.stderr
    for what, result in refusals.items():
        print(f"{what}: exit {result.returncode}: {result.stderr.strip()[-300:]}")
        assert result.returncode == 1, (what, result.stdout, result.stderr)
        assert "Traceback" not in result.stderr and "published" not in result.stderr
    assert "cannot reach the domain" in refusals["no certificate: list"].stderr
    for what in ("station: drive", "station: reconfigure"):  # known from the rules at once
        assert "denied: the access rules of" in refusals[what].stderr, refusals[what].stderr
    # a node manager assignment from the station's identity gets no answer
    start = ("import sys; from zccm.deploy.domain import load_domain, open_session\n"
             "s = open_session(load_domain(sys.argv[1]))\n"
             "r = list(s.get('zccm/@node/robot/start', payload=b'{}', timeout=3))\n"
             "print(len(r)); s.close()")
    answered = lab.run("stranger", [sys.executable, "-c", start, str(hosts.domain)],
                       env=dict(os.environ, ZCCM_IDENTITY="station"))
    assert answered.stdout.strip() == "0", answered.stderr
    noise = stranger("operator", hosts.domain, "config", "get", "thesis-h1/sensor", "noise")
    assert noise.returncode == 0 and json.loads(noise.stdout) == 0.0, noise.stderr
    assert launcher.process.poll() is None, launcher.text  # still running, as it should
    launcher.process.send_signal(signal.SIGINT)
    assert finished(launcher, timeout=120) == 130, launcher.text
    report = json.loads((out / "launch.json").read_text())
    assert all(i["restarts"] == 0 and not i["error"] for i in report["instances"].values())


def test_a_fleet_with_a_host_per_robot_keeps_its_formation_and_goes_on_without_one_cut(
        lab: Lab, tmp_path: Path) -> None:
    """fleet_virtual.yaml, its three robots and the monitor each on a host of their own:
    robot 3 pushed at t = 5 s and taken back over the lab network, then its host cut for
    good at 6.5 s. It is named and given up (the robots are expendable), its simulated time
    stops with the clock's ticks and its node manager ends it; the two others stand through
    the loss (ClockFollower.report, RIDE_OUT) and keep their places to the end."""
    hosts = Hosts(lab, tmp_path, lease=3.0, nodes=("robot0", "robot1", "robot2", "station"))
    probe = Lines(lab.start("station", [sys.executable, "-c", CLOCK_PROBE, str(hosts.domain),
                                        "fleet-virtual"], cwd=ROOT))
    launcher, out = hosts.launch(DEPLOYMENTS / "fleet_virtual.yaml", "--set",
                                 "monitor.duration=11")
    # the probe reads the clock every 0.1 s of wall time, which may step over 6.5
    probe.wait_until(lambda line: line.startswith("clock ") and float(line[6:]) >= 6.5,
                     "with the clock at 6.5 s or later", timeout=180)
    cut = time.monotonic()
    lab.cut("robot2")
    assert finished(launcher, timeout=240) == 0, launcher.text[-3000:]
    named = launcher.wait("robot2: unreachable", timeout=1)
    assert "lost, expendable: robot2, structure2" in launcher.text
    hosts.managers["robot2"].wait("robot2: stopping container", timeout=60)
    report = json.loads((out / "fleet_report.json").read_text())
    heard, error = report["last_heard_s"], report["formation_error_m"]
    assert heard["robot2"] < 7.5 and min(heard["robot0"], heard["robot1"]) > 10.5, heard
    assert error["max_after_push"] > 0.08 and error["final"] < 0.7 * error["max_after_push"]
    for node in ("robot0", "robot1", "robot2", "station"):  # each ran its own part
        assert read_launch_nodes(out)[node], node
    print(f"formation error after the push {error['max_after_push']:.3f} m, at 11 s"
          f" {error['final']:.3f} m; robot2 named {named - cut:.1f} s after the cut,"
          f" simulated time stood {longest_stand(probe, cut):.1f} s of wall time")


def longest_stand(probe: Lines, since: float) -> float:
    """The longest wall time the probe's clock read the same after ``since``."""
    readings = [(when, line) for when, line in probe.lines
                if when >= since and line.startswith("clock")]
    longest, began, value = 0.0, since, None
    for when, line in readings:
        if line != value:
            began, value = when, line
        longest = max(longest, when - began)
    return longest


def read_launch_nodes(out: Path) -> dict[str, list[str]]:
    """The instances launch.json says ran on each node."""
    launched = json.loads((out / "launch.json").read_text())["instances"]
    nodes: dict[str, list[str]] = {}
    for name, entry in launched.items():
        nodes.setdefault(entry["node"], []).append(name)
    return nodes

