"""Byte links to and from a robot: TCP (MobileSim, AMRISim, a serial-to-Ethernet bridge) and
serial ports (the Pioneer's own, or a pseudo-terminal standing in for it).

An address is ``tcp/HOST:PORT`` (also ``tcp://HOST:PORT``) or ``serial:///dev/ttyUSB0?baud=9600``.
Serial ports are set up with ``termios`` (raw, 8N1, no flow control), as the Pioneer wants.
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import socket
import termios
import tty
from dataclasses import dataclass
from urllib.parse import parse_qs, urlparse

from zccm.errors import DeviceError

BAUDS = {9600: termios.B9600, 19200: termios.B19200, 38400: termios.B38400,
         57600: termios.B57600, 115200: termios.B115200}


class LinkError(DeviceError):
    """The link cannot be opened, or it went away: the robot's world, said without a
    traceback."""


@dataclass(frozen=True)
class Address:
    kind: str  # "tcp" or "serial"
    target: str  # host, or the device's path
    port: int = 0
    baud: int = 9600

    def __str__(self) -> str:
        if self.kind == "tcp":
            return f"tcp/{self.target}:{self.port}"
        return f"serial://{self.target}?baud={self.baud}"


def parse_address(text: str) -> Address:
    """An address from a plan, or ValueError saying what a right one looks like."""
    tcp = re.fullmatch(r"tcp(?:/|://)(\[[^\]]+\]|[^:/]+):(\d{1,5})", text)
    if tcp:
        port = int(tcp.group(2))
        if not 0 < port < 65536:
            raise ValueError(f"'{text}': the port must be 1 to 65535")
        return Address("tcp", tcp.group(1).strip("[]"), port)
    if text.startswith("serial://"):
        parts = urlparse(text)
        query = parse_qs(parts.query)
        unknown = set(query) - {"baud"}
        if unknown or not parts.path:
            raise ValueError(f"'{text}': expected serial:///dev/DEVICE?baud=9600")
        baud_text = query.get("baud", ["9600"])[0]
        baud = int(baud_text) if baud_text.isdigit() else -1
        if baud not in BAUDS:
            raise ValueError(f"'{text}': baud must be one of {', '.join(map(str, BAUDS))}")
        return Address("serial", parts.path, baud=baud)
    raise ValueError(f"'{text}': expected tcp/HOST:PORT (e.g. tcp/127.0.0.1:8101) or "
                     "serial:///dev/DEVICE?baud=9600")


class Link:
    """A byte stream over a file descriptor: a socket or a tty."""

    def __init__(self, fd: int, owner: socket.socket | None = None, what: str = "") -> None:
        self.fd = fd
        self.owner = owner
        self.what = what

    def read(self, timeout: float) -> bytes:
        """What has arrived within ``timeout`` (b"" if nothing); LinkError if the link is gone."""
        try:
            ready, _, _ = select.select([self.fd], [], [], timeout)
            if not ready:
                return b""
            data = os.read(self.fd, 4096)
        except OSError as exc:
            raise LinkError(f"{self.what}: {exc.strerror or exc}") from None
        if not data:
            raise LinkError(f"{self.what}: closed by the other end")
        return data

    def write(self, data: bytes) -> None:
        try:
            while data:
                data = data[os.write(self.fd, data):]
        except OSError as exc:
            raise LinkError(f"{self.what}: {exc.strerror or exc}") from None

    def set_baud(self, baud: int) -> None:
        """Switch a serial line's speed (after HOSTBAUD); nothing on a socket."""
        if self.owner is None and os.isatty(self.fd):
            attributes = termios.tcgetattr(self.fd)
            attributes[4] = attributes[5] = BAUDS[baud]
            termios.tcsetattr(self.fd, termios.TCSADRAIN, attributes)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            if self.owner is not None:
                self.owner.close()
            else:
                os.close(self.fd)


def open_link(address: Address, timeout: float = 3.0) -> Link:
    """Connect to the robot at ``address``, or LinkError naming what went wrong."""
    if address.kind == "tcp":
        try:
            sock = socket.create_connection((address.target, address.port), timeout)
        except OSError as exc:
            raise LinkError(f"cannot connect to {address}: {exc.strerror or exc} (is the robot "
                            "or simulator listening there?)") from None
        if sock.getsockname() == sock.getpeername():
            # With nothing listening on a port of the ephemeral range, the kernel can pick that
            # very port as the source: the socket is then connected to itself, and would read
            # back its own SYNC packets.
            sock.close()
            raise LinkError(f"cannot connect to {address}: nothing listens there (is the robot "
                            "or simulator listening there?)")
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(True)
        return Link(sock.fileno(), sock, str(address))
    if not os.path.exists(address.target):
        raise LinkError(f"no serial port {address.target} (is the robot's cable plugged in? "
                        "`ls /dev/ttyUSB* /dev/ttyS*` lists the ports)")
    try:
        fd = os.open(address.target, os.O_RDWR | os.O_NOCTTY)
    except OSError as exc:
        hint = " (add yourself to the 'dialout' group)" if exc.errno == 13 else ""
        raise LinkError(f"cannot open {address.target}: {exc.strerror}{hint}") from None
    raw_line(fd, address.baud)
    return Link(fd, None, str(address))


def raw_line(fd: int, baud: int) -> None:
    """Raw 8N1 at ``baud``, no flow control, reads that return what is there."""
    if not os.isatty(fd):
        return
    tty.setraw(fd)
    attributes = termios.tcgetattr(fd)
    attributes[2] = (attributes[2] & ~(termios.CSTOPB | termios.PARENB | termios.CRTSCTS)
                     ) | termios.CLOCAL | termios.CREAD | termios.CS8
    attributes[4] = attributes[5] = BAUDS[baud]
    termios.tcsetattr(fd, termios.TCSANOW, attributes)
    termios.tcflush(fd, termios.TCIOFLUSH)


class TcpServer:
    """A listening socket that takes one client at a time, as the robot's port does."""

    def __init__(self, host: str, port: int) -> None:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.socket = socket.socket(family, socket.SOCK_STREAM)
        self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.socket.bind((host, port))
        except OSError as exc:
            self.socket.close()
            raise LinkError(f"cannot listen on tcp/{host}:{port}: {exc.strerror}") from None
        self.socket.listen(1)
        self.port = self.socket.getsockname()[1]

    def accept(self, timeout: float) -> Link | None:
        ready, _, _ = select.select([self.socket], [], [], timeout)
        if not ready:
            return None
        client, peer = self.socket.accept()
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return Link(client.fileno(), client, f"client {peer[0]}:{peer[1]}")

    def close(self) -> None:
        self.socket.close()


class PseudoTerminal:
    """A serial port made in software: the robot holds the master end, and a client opens
    ``path`` as it would /dev/ttyUSB0."""

    def __init__(self, link_path: str | None = None) -> None:
        self.master, slave = os.openpty()
        raw_line(slave, 9600)
        tty.setraw(self.master)
        self.path = os.ttyname(slave)
        self._slave = slave  # held open, so the line stays up between clients
        self.link_path = link_path
        if link_path:
            try:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(link_path)
                os.symlink(self.path, link_path)
            except OSError as exc:
                self.link_path = None
                self.close()
                raise LinkError(f"cannot link the serial line at {link_path}: "
                                f"{exc.strerror}") from None
        self.link = Link(self.master, None, f"serial line {self.path}")

    def close(self) -> None:
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self.link_path:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.link_path)
