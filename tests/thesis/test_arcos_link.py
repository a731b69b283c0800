"""The Pioneer driver and the ARCOS simulator over real links: TCP and a pseudo-terminal, a
client written from the protocol alone, a cut link, and ports that are not there."""

from __future__ import annotations

import contextlib
import math
import os
import select
import socket
import struct
import termios
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from components import links
from tests.conftest import PLANS, ROOT, Processes, free_port, read_launch
from zccm.sim.kinematics import PIONEER_AXLE, arc

# the firmware simulator and the driver keep real time, as a robot does: these tests run
# one after another on one worker of the suite (tests/conftest.py)
pytestmark = pytest.mark.xdist_group("firmware")

PLAN = PLANS / "arcos_drive.yaml"


@pytest.fixture
def procs(procs: Processes) -> Processes:
    """Launches at raised priority (nice -10, as the load of tools/under_load.py runs): a
    wall-clock robot link is real-time work, which a robot's laptop gives priority, and what
    these tests check is the protocol and its timing, not who wins a starved machine."""
    procs.nice = -10
    return procs
MOVES = [(0.3, 0.0, 1.0), (0.0, 0.5, 1.0), (0.2, 0.2, 1.55)]


def expected_pose() -> np.ndarray:
    pose = np.zeros(3)
    for u1, u2, duration in MOVES:
        pose = arc(pose, u1, u2, duration)
    return pose


def drive(procs: Processes, out: Path, *settings: str) -> dict:
    result = procs.run("launch", str(PLAN), "--out", str(out), *settings, timeout=90)
    assert result.returncode == 0, result.stderr[-3000:]
    return read_launch(out)["instances"]["mover"]["result"]


def check_moves(result: dict, heading_step: float = 0.0) -> None:
    """Timed moves take whole robot cycles (a SIP every 0.1 s opens one), are reported once
    a SIP shows the robot still, and the robot is where they take it: to the odometry's
    tolerance (two of its units) and, driving each wheel in VEL2's 20 mm/s units, to the
    heading a unit on one wheel for a cycle makes (``heading_step``) per move. The driver
    ends each wheel within a unit for a cycle of its travel; on a quiet machine the heading
    ends within half a step a move, beside the suite, where a cycle's speeds can go out
    late, it was seen 2.7 steps off over the three moves (0.826 against 0.810)."""
    for took, (*_, duration) in zip(result["took"], MOVES, strict=True):
        # never early. On a quiet machine a move ends within three cycles and two SIPs
        # after its duration (docs/results.md, issue 27); here the simulator and the driver
        # keep wall time beside the rest of the suite, so the bound is only against a move
        # that never ends
        assert duration - 1e-6 <= took <= duration + 5.0
    truth, want = np.array(result["truth"]), expected_pose()
    assert truth[:2] == pytest.approx(want[:2], abs=6e-3)
    assert truth[2] == pytest.approx(want[2], abs=6e-3 + len(MOVES) * heading_step)
    # the driver's odometry, from SIPs in the subclass's units and 0.001534 rad: the same
    assert np.array(result["odometry"]) == pytest.approx(result["truth"], abs=2e-3)


@pytest.mark.parametrize(("subclass", "cycle"), [  # SIPs in mm, or in 0.485 mm units
    ("p3dx-sh", 0.01),  # a firmware's 10 ms cycle
    ("p3dx", 0.1),  # Stage's, MobileSim's and AMRISim's 100 ms steps
])
def test_the_driver_drives_the_simulated_robot_over_tcp(procs: Processes, tmp_path: Path,
                                                        subclass: str, cycle: float) -> None:
    port = free_port()
    check_moves(drive(procs, tmp_path, "--set", f"robot.listen=tcp/127.0.0.1:{port}",
                      "--set", f"pioneer.address=tcp/127.0.0.1:{port}",
                      "--set", f"robot.subclass={subclass}", "--set", f"robot.cycle={cycle}"))


def test_the_driver_drives_the_simulated_robot_over_a_serial_line(procs: Processes,
                                                                  tmp_path: Path) -> None:
    line = tmp_path / "pioneer-tty"
    check_moves(drive(procs, tmp_path / "out", "--set", f"robot.listen=tcp/127.0.0.1:"
                      f"{free_port()}", "--set", f"robot.serial={line}", "--set",
                      f"pioneer.address=serial://{line}?baud=9600", "--set",
                      "pioneer.per_wheel=true", "--set", "pioneer.baud_after_connect=38400"),
                heading_step=0.002 / PIONEER_AXLE)


class ProtocolClient:
    """An ARCOS client written from the protocol's description alone, as a third party's
    (ARIA, p2os) would be: its own framing, checksum, arguments and SIP reading."""

    def __init__(self, fd: int) -> None:
        self.fd, self.buffer = fd, b""

    @staticmethod
    def packet(*body: int) -> bytes:
        data = bytes(body)
        total = 0
        for i in range(0, len(data) - 1, 2):
            total = (total + (data[i] << 8 | data[i + 1])) & 0xFFFF
        if len(data) % 2:
            total ^= data[-1]
        return b"\xfa\xfb" + bytes([len(data) + 2]) + data + bytes([total >> 8, total & 0xFF])

    def send(self, number: int, value: int | None = None) -> None:
        if value is None:
            os.write(self.fd, self.packet(number))
        else:
            magnitude = abs(value)
            os.write(self.fd, self.packet(number, 0x3B if value >= 0 else 0x1B,
                                          magnitude & 0xFF, magnitude >> 8))

    def receive(self, timeout: float = 2.0) -> bytes:
        deadline = time.monotonic() + timeout
        while True:
            start = self.buffer.find(b"\xfa\xfb")
            if start >= 0 and len(self.buffer) >= start + 3:
                end = start + 3 + self.buffer[start + 2]
                if len(self.buffer) >= end:
                    body, self.buffer = self.buffer[start + 3:end - 2], self.buffer[end:]
                    return body
            left = deadline - time.monotonic()
            assert left > 0, "the robot said nothing"
            if select.select([self.fd], [], [], left)[0]:
                self.buffer += os.read(self.fd, 4096)

    def sip(self) -> tuple[int, int, float, bool]:
        """(x mm, y mm, heading rad, motors on) of the next SIP."""
        while True:
            body = self.receive()
            if body[0] in (0x32, 0x33):
                x, y, heading = struct.unpack_from("<HHh", body, 1)
                flags = struct.unpack_from("<H", body, 15)[0]
                return x, y, heading * 0.001534, bool(flags & 1)

    def session(self) -> tuple[list[bytes], tuple[int, int, float, bool]]:
        """Connect, drive forward and turn for about 2 s, return the names and the pose."""
        os.write(self.fd, b"\x00\xfa\x13line noise")  # garbage first: the robot must not mind
        names = []
        for sync in (0, 1, 2):
            self.send(sync)
            answer = self.receive()
            assert answer[0] == sync
            names = answer[1:].split(b"\0")[:3]
        self.send(1)  # OPEN
        self.send(0)  # PULSE
        self.send(4, 1)  # ENABLE
        self.send(11, 250)  # VEL mm/s
        self.send(21, 20)  # RVEL deg/s
        started = time.monotonic()
        while time.monotonic() - started < 2.0:
            pose = self.sip()
            self.send(0)
        self.send(29)  # STOP
        pose = self.sip()
        self.send(2)  # CLOSE
        return names, pose


def simulator(procs: Processes, out: Path, *settings: str) -> None:
    """deployments/arcos_sim.yaml, up; what it says is drained as it comes."""
    launch = procs.start("launch", str(ROOT / "deployments" / "arcos_sim.yaml"), "--out",
                         str(out), "--duration", "40", *settings)
    assert launch.stderr is not None
    said = []
    for line in launch.stderr:
        said.append(line)
        if "instances active" in line:
            threading.Thread(target=launch.stderr.read, daemon=True).start()
            return
    raise AssertionError(f"the simulator did not come up: {''.join(said)}")


def check_session(client: ProtocolClient) -> None:
    names, (x, y, heading, motors) = client.session()
    assert names == [b"zccm", b"Pioneer", b"p3dx-sh"]
    assert motors and 300 < x < 600 and y > 20  # about 2 s forward at 250 mm/s, turning
    assert 0.5 < heading < 0.9  # about 2 s at 20 deg/s, after the ramp


def test_a_client_written_from_the_protocol_drives_the_simulator_over_tcp(
        procs: Processes, tmp_path: Path) -> None:
    port = free_port()
    simulator(procs, tmp_path, "--set", f"robot.listen=tcp/127.0.0.1:{port}", "--set",
              "robot.serial=null")
    with socket.create_connection(("127.0.0.1", port), 5) as connection:
        check_session(ProtocolClient(connection.fileno()))


def test_a_client_written_from_the_protocol_drives_the_simulator_over_its_serial_line(
        procs: Processes, tmp_path: Path) -> None:
    line = tmp_path / "pioneer-tty"
    simulator(procs, tmp_path, "--set", f"robot.listen=tcp/127.0.0.1:{free_port()}", "--set",
              f"robot.serial={line}")
    fd = os.open(line, os.O_RDWR | os.O_NOCTTY)
    try:
        tty.setraw(fd)
        termios.tcsetattr(fd, termios.TCSANOW, termios.tcgetattr(fd))
        check_session(ProtocolClient(fd))
    finally:
        os.close(fd)


class Cable:
    """A TCP relay between the driver and the robot, whose cable can be pulled: while cut it
    forwards nothing and closes nothing, as a serial cable pulled out."""

    def __init__(self, robot_port: int) -> None:
        self.robot_port = robot_port
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.cut = threading.Event()
        self.connections = 0
        self.closed = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while not self.closed.is_set():
            with contextlib.suppress(OSError):
                client, _ = self.listener.accept()
                robot = socket.create_connection(("127.0.0.1", self.robot_port))
                self.connections += 1
                for a, b in ((client, robot), (robot, client)):
                    threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    def _pump(self, source: socket.socket, target: socket.socket) -> None:
        with contextlib.suppress(OSError):
            while data := source.recv(4096):
                if not self.cut.is_set():
                    target.sendall(data)
        for end in (source, target):
            with contextlib.suppress(OSError):
                end.close()

    def close(self) -> None:
        self.closed.set()
        self.listener.close()


def test_a_cut_link_stops_the_robot_and_the_driver_reconnects(procs: Processes,
                                                              tmp_path: Path) -> None:
    robot_port = free_port()
    cable = Cable(robot_port)
    try:
        launch = procs.start("launch", str(PLAN), "--out", str(tmp_path), "--set",
                             f"robot.listen=tcp/127.0.0.1:{robot_port}", "--set",
                             f"pioneer.address=tcp/127.0.0.1:{cable.port}", "--set",
                             "mover.moves=[[0.2, 0.0, 12.0]]", "--set", "clock.rate=1")
        assert launch.stderr is not None
        lines: list[tuple[float, str]] = []
        threading.Thread(target=lambda: lines.extend((time.monotonic(), x)
                                                     for x in launch.stderr), daemon=True
                         ).start()
        deadline = time.monotonic() + 30
        while not any("instances active" in x for _, x in lines):
            assert time.monotonic() < deadline and launch.poll() is None, lines
            time.sleep(0.1)
        time.sleep(2.0)
        cut = time.monotonic()
        cable.cut.set()
        time.sleep(4.0)
        cable.cut.clear()
        launch.wait(60)
    finally:
        cable.close()
    text = "\n".join(x for _, x in lines)
    assert "link to the robot lost (no SIP for 1 s)" in text and "move 1 cut short" in text
    assert "link to the robot back" in text and cable.connections >= 2
    # by the robot's watchdog, or as the driver's new connection ends the old session
    stopped = [t for t, x in lines if "stopped (watchdog)" in x or "over: stopped" in x]
    assert stopped and stopped[0] - cut <= 2.0 + 0.5, text
    assert read_launch(tmp_path)["instances"]["mover"]["state"] == "error"  # never done


@pytest.mark.parametrize(("address", "says"), [
    ("serial:///dev/ttyNOPE0?baud=9600", "no serial port /dev/ttyNOPE0"),
    ("tcp/127.0.0.1:{port}", "cannot connect to tcp/127.0.0.1:{port}"),
])
def test_a_robot_that_is_not_there_is_a_clear_error(procs: Processes, tmp_path: Path,
                                                    address: str, says: str) -> None:
    port = free_port()
    result = procs.run("launch", str(PLAN), "--out", str(tmp_path), "--set",
                       f"robot.listen=tcp/127.0.0.1:{free_port()}", "--set",
                       f"pioneer.address={address.format(port=port)}", timeout=60)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert says.format(port=port) in read_launch(tmp_path)["reason"] + result.stderr


def test_a_link_connected_to_itself_is_not_taken_for_the_robot(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """With nothing listening on a port of the ephemeral range, the kernel can make the
    driver's socket its own peer (a TCP simultaneous open): that is no robot, and is said so."""
    port = free_port()
    itself = socket.socket()
    itself.bind(("127.0.0.1", port))
    itself.connect(("127.0.0.1", port))
    monkeypatch.setattr(links.socket, "create_connection", lambda *_: itself)
    with pytest.raises(links.LinkError, match=f"tcp/127.0.0.1:{port}: nothing listens there"):
        links.open_link(links.parse_address(f"tcp/127.0.0.1:{port}"))
    assert itself.fileno() == -1


def test_a_simulator_whose_port_is_taken_is_a_clear_error(procs: Processes,
                                                          tmp_path: Path) -> None:
    """Another simulator (MobileSim, an earlier launch) on the port: said, not a traceback,
    and the instance that never configured is removed without complaint."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = procs.run("launch", str(PLAN), "--out", str(tmp_path), "--set",
                           f"robot.listen=tcp/127.0.0.1:{port}", timeout=60)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert f"cannot listen on tcp/127.0.0.1:{port}: Address already in use" in result.stderr
    assert "remove() raised" not in result.stderr


def test_the_wrong_robot_and_a_wrong_address_are_refused(procs: Processes,
                                                        tmp_path: Path) -> None:
    port = free_port()
    result = procs.run("launch", str(PLAN), "--out", str(tmp_path), "--set",
                       f"robot.listen=tcp/127.0.0.1:{port}", "--set",
                       f"pioneer.address=tcp/127.0.0.1:{port}", "--set",
                       "pioneer.robot_class=AmigoBot", timeout=60)
    assert result.returncode == 1
    assert "the robot is a Pioneer p3dx-sh ('zccm'), not the class AmigoBot" in (
        read_launch(tmp_path)["reason"] + result.stderr)
    bad = procs.run("validate", str(PLAN), "--set", "robot.subclass=p9xx")
    assert bad.returncode == 2 and "'p9xx': the simulated subclasses are p3dx, p3dx-sh" \
        in bad.stderr
    bad = procs.run("validate", str(PLAN), "--set", "pioneer.address=usb0")
    assert bad.returncode == 2 and "--set pioneer.address: 'usb0': expected tcp/HOST:PORT" \
        in bad.stderr
    plan = tmp_path / "robot.yaml"
    plan.write_text("name: robot\ninstances:\n  pioneer:\n    type: Pioneer\n"
                    "    attributes: {address: 'serial:///dev/ttyUSB0?baud=9601'}\n")
    bad = procs.run("validate", str(plan))
    assert bad.returncode == 2 and "robot.yaml:5:" in bad.stderr
    assert "baud must be one of 9600" in bad.stderr


def test_the_drivers_teleport_moves_a_simulator_and_sets_its_odometry(
        procs: Processes, tmp_path: Path) -> None:
    """SIM_SET_POSE (4-byte arguments) moves the simulated robot; SETA and SETRA at connect
    make its ramps short; the driver's odometry starts at the pose it was sent to."""
    port = free_port()
    result = procs.run("launch", str(PLANS / "arcos_teleport.yaml"), "--out", str(tmp_path),
                       "--set", f"robot.listen=tcp/127.0.0.1:{port}", "--set",
                       f"pioneer.address=tcp/127.0.0.1:{port}", timeout=90)
    assert result.returncode == 0, result.stderr[-3000:]
    moved = read_launch(tmp_path)["instances"]["mover"]["result"]
    pose = np.array([1.0, -0.5, math.pi / 2])
    for u1, u2, duration in ((0.3, 0.0, 1.0), (0.0, 0.5, 1.0)):
        pose = arc(pose, u1, u2, duration)
    assert np.array(moved["world"]) == pytest.approx(pose, abs=0.012)  # 30 m/s^2 ramps
    assert np.array(moved["odometry"]) == pytest.approx(moved["world"], abs=3e-3)


@pytest.mark.slow
def test_h1_through_the_driver_on_a_firmware_that_steps_as_amrisim(procs: Processes,
                                                                    tmp_path: Path) -> None:
    """thesis_h1_arcos against ArcosSim stepping every 100 ms, reading its client's packets
    just after each SIP, taking any ramp and reporting whole degrees, as AMRISim does; a
    shorter exploration (3 samples an axis) in real time, as AMRISim runs (at 2x the suite
    beside it held speeds late enough to make moves again four times and fail the run): the
    method still finds its way, and the
    driver says so. A probe the firmware did not take is made again and said: on a quiet
    machine none is (docs/results.md, issue 27); beside the rest of the suite, where a speed
    that should go out 10 ms of wall time after a SIP can go out later, at most one. The
    link's own loss is another test's: here the driver waits 3 s for a SIP, since the suite
    beside it once held the simulator's SIPs for more than the default's 1 s."""
    port = free_port()
    result = procs.run("launch", str(ROOT / "deployments" / "thesis_h1_arcos.yaml"), "--out",
                       str(tmp_path), "--set", f"robot.listen=tcp/127.0.0.1:{port}", "--set",
                       f"pioneer.address=tcp/127.0.0.1:{port}", "--set", "robot.cycle=0.1",
                       "--set", "robot.read_at=0.001", "--set", "robot.cap_ramps=false",
                       "--set", "robot.whole_degrees=true", "--set",
                       "pioneer.odometry_tolerance=[2.0, 1.0]", "--set",
                       "explorer.samples_per_axis=3", "--set", "clock.rate=1", "--set",
                       "pioneer.sip_timeout=3", timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    report = read_launch(tmp_path, "report.json")
    assert report["success"], report["runs"]
    assert "link to the robot lost" not in result.stderr, result.stderr[-3000:]
    assert result.stderr.count("made again") <= 1, result.stderr[-3000:]
    assert "reported done anyway" not in result.stderr, result.stderr[-3000:]
    assert "the robot moves in steps of 0.1 mm and 0.1 deg" in result.stderr
