"""A user-space link emulator: delay, jitter, rate limit, loss and outages on an Ethernet link.

Where kernel netem is not available, this stands in the middle of a link: it bridges two
network interfaces (say the two veths of a namespace between a robot host and the lab's
bridge), reading every frame from one with a raw packet socket and sending it out of the
other when its time has come. Frames keep their order in each direction (jitter bunches them
as a WiFi link does, it does not reorder TCP), so what the hosts see is a slower, burstier
link, not a broken one.

    python tools/linkemu.py IFACE_A IFACE_B [--delay MS] [--jitter MS] [--rate MBIT] [--loss P]

It prints ``ready`` once both interfaces are open, then reads commands from stdin, one per
line: ``delay MS [JITTER_MS]``, ``rate MBIT`` (0: unlimited), ``loss P``, ``down`` (drop
every frame), ``up``, ``outage SECONDS`` (down, then up again) and ``stats``; on ``quit`` or
end of input it prints its counters as JSON and exits. Needs root (raw sockets).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import select
import socket
import sys
import time

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
SOL_PACKET = 263
PACKET_VNET_HDR = 15  # frames come with a virtio header, so offloaded (GSO) frames pass whole
MAX_FRAME = 65536 + 64


class Direction:
    """One way of the link: frames waiting for their release time, in arrival order."""

    def __init__(self, out: socket.socket) -> None:
        self.out = out
        self.queue: collections.deque[tuple[float, bytes]] = collections.deque()
        self.last_release = 0.0
        self.wire_free = 0.0
        self.passed = self.dropped = self.bytes = 0


class Link:
    def __init__(self, a: str, b: str, delay_ms: float, jitter_ms: float, rate_mbit: float,
                 loss: float, seed: int) -> None:
        self.sockets = [_open(a), _open(b)]
        self.ways = [Direction(self.sockets[1]), Direction(self.sockets[0])]
        self.delay, self.jitter = delay_ms / 1000, jitter_ms / 1000
        self.rate = rate_mbit * 1e6 / 8  # bytes per second, 0: unlimited
        self.loss = loss
        self.random = random.Random(seed)
        self.down_until: float | None = None  # inf: down until "up"

    def command(self, line: str) -> str | None:
        words = line.split()
        if not words:
            return None
        verb, args = words[0], [float(w) for w in words[1:]]
        now = time.monotonic()
        if verb == "delay":
            self.delay = args[0] / 1000
            self.jitter = args[1] / 1000 if len(args) > 1 else 0.0
        elif verb == "rate":
            self.rate = args[0] * 1e6 / 8
        elif verb == "loss":
            self.loss = args[0]
        elif verb == "down":
            self.down_until = float("inf")
        elif verb == "up":
            self.down_until = None
        elif verb == "outage":
            self.down_until = now + args[0]
        elif verb == "stats":
            return json.dumps(self.stats())
        else:
            return f"unknown command {verb!r}"
        return "ok"

    def stats(self) -> dict[str, int]:
        return {f"{name}_{what}": getattr(way, what) for name, way in zip(("ab", "ba"), self.ways,
                                                                          strict=True)
                for what in ("passed", "dropped", "bytes")}

    def _is_down(self, now: float) -> bool:
        if self.down_until is not None and now >= self.down_until:
            self.down_until = None
        return self.down_until is not None

    def receive(self, index: int) -> None:
        sock, way = self.sockets[index], self.ways[index]
        while True:
            try:
                frame, address = sock.recvfrom(MAX_FRAME)
            except BlockingIOError:
                return
            if address[2] == PACKET_OUTGOING:  # our own sends, seen again
                continue
            now = time.monotonic()
            if self._is_down(now) or (self.loss and self.random.random() < self.loss):
                way.dropped += 1
                continue
            release = now + max(0.0, self.delay + self.random.uniform(-self.jitter,
                                                                      self.jitter))
            release = max(release, way.last_release)
            if self.rate:
                release = max(release, way.wire_free)
                way.wire_free = release + len(frame) / self.rate
            way.last_release = release
            way.queue.append((release, frame))

    def release_due(self) -> float | None:
        """Send what is due; return the time of the next release, if any."""
        now = time.monotonic()
        nearest = None
        for way in self.ways:
            while way.queue and way.queue[0][0] <= now:
                _, frame = way.queue.popleft()
                try:
                    way.out.send(frame)
                    way.passed += 1
                    way.bytes += len(frame)
                except OSError:
                    way.dropped += 1
            if way.queue:
                due = way.queue[0][0]
                nearest = due if nearest is None else min(nearest, due)
        return nearest


def _open(interface: str) -> socket.socket:
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    sock.setsockopt(SOL_PACKET, PACKET_VNET_HDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 8 << 20)
    sock.bind((interface, ETH_P_ALL))
    sock.setblocking(False)
    return sock


def serve(link: Link) -> dict[str, int]:
    control = sys.stdin.fileno()
    os.set_blocking(control, False)
    pending = b""
    print("ready", flush=True)
    while True:
        nearest = link.release_due()
        timeout = None if nearest is None else max(0.0, nearest - time.monotonic())
        if link.down_until not in (None, float("inf")):
            timeout = min(timeout if timeout is not None else 1.0, 0.05)
        readable, _, _ = select.select([*link.sockets, control], [], [], timeout)
        for index, sock in enumerate(link.sockets):
            if sock in readable:
                link.receive(index)
        if control in readable:
            chunk = os.read(control, 4096)
            if not chunk:
                return link.stats()
            pending += chunk
            *lines, pending = pending.split(b"\n")
            for line in lines:
                text = line.decode().strip()
                if text == "quit":
                    return link.stats()
                try:
                    answer = link.command(text)
                except (ValueError, IndexError):
                    answer = f"bad command {text!r}"
                if answer is not None:
                    print(answer, flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("a", help="one interface of the link")
    parser.add_argument("b", help="the other interface")
    parser.add_argument("--delay", type=float, default=0.0, help="one-way delay, ms")
    parser.add_argument("--jitter", type=float, default=0.0, help="delay varies by +- this, ms")
    parser.add_argument("--rate", type=float, default=0.0, help="Mbit/s each way (0: no limit)")
    parser.add_argument("--loss", type=float, default=0.0, help="probability a frame is lost")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    try:
        link = Link(args.a, args.b, args.delay, args.jitter, args.rate, args.loss, args.seed)
    except OSError as exc:
        print(f"error: cannot open {args.a} and {args.b}: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(serve(link)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
