"""Latency of the live view: from a put to the Foxglove WebSocket frame, against raw Zenoh.

    python tools/bench/view_latency.py [--seconds S] [--rate HZ]

A publisher process puts a small JSON message carrying its wall time at ``--rate`` Hz on a
data key. In the same run: a plain Zenoh subscriber in a process of its own (the baseline:
put to Zenoh callback), and `zccm view` with a WebSocket client of the Foxglove protocol in
this process (put to the frame's arrival), twice at once: one client offering the
protocol's current name (foxglove.sdk.v1), one only its older name (foxglove.websocket.v1,
as Lichtblick and older Foxglove Studio builds do), both on the view's one port. All read the
machine's wall clock; the bench prints the median and p99 of each and their ratios to raw.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import websockets

ROOT = Path(__file__).resolve().parent.parent.parent
KEY = "zccm/bench/pinger/ping"
PUBLISHER = r'''
import json, sys, time
from zccm.deploy.domain import load_domain, open_session
seconds, rate = float(sys.argv[1]), float(sys.argv[2])
session = open_session(load_domain(None))
publisher = session.declare_publisher(sys.argv[3], encoding="application/json;bench.Ping")
time.sleep(2.0)
end = time.monotonic() + seconds
while time.monotonic() < end:
    publisher.put(json.dumps({"sent_ns": time.time_ns()}))
    time.sleep(1 / rate)
session.close()
'''
RAW = r'''
import json, sys, time
from zccm.deploy.domain import load_domain, open_session
latencies = []
session = open_session(load_domain(None))
session.declare_subscriber(sys.argv[2], lambda s: latencies.append(
    time.time_ns() - json.loads(s.payload.to_bytes())["sent_ns"]))
time.sleep(float(sys.argv[1]))
print(json.dumps(latencies))
session.close()
'''


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")


async def through_view(port: int, seconds: float, offered: str) -> list[int]:
    latencies: list[int] = []
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[offered],
                                  max_size=None) as ws:
        assert ws.subprotocol == offered, ws.subprotocol
        end = time.monotonic() + seconds
        subscribed = False
        while time.monotonic() < end:
            try:
                frame = await asyncio.wait_for(ws.recv(), max(end - time.monotonic(), 0.01))
            except TimeoutError:
                break
            if isinstance(frame, str) and not subscribed:
                message = json.loads(frame)
                if message["op"] == "advertise":
                    for channel in message["channels"]:
                        if channel["topic"] == KEY:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                                {"id": 1, "channelId": channel["id"]}]}))
                            subscribed = True
            elif isinstance(frame, bytes) and frame[0] == 1:
                arrived = time.time_ns()
                sent = json.loads(json.loads(frame[13:])["json"])["sent_ns"]
                latencies.append(arrived - sent)
    return latencies


def summary(latencies: list[int]) -> tuple[float, float]:
    ordered = sorted(latencies)
    return (statistics.median(ordered) / 1e3,
            ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))] / 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=100.0)
    args = parser.parse_args()
    env = dict(os.environ, ZCCM_PORT=os.environ.get("ZCCM_PORT", "18780"))
    port = free_port()
    listen = args.seconds + 4.0
    view = subprocess.Popen([sys.executable, "-m", "zccm", "view", "--port", str(port),
                             "--duration", str(listen + 2)], env=env,
                            stderr=subprocess.DEVNULL)
    raw = subprocess.Popen([sys.executable, "-c", RAW, str(listen), KEY], env=env,
                           stdout=subprocess.PIPE, text=True)
    time.sleep(1.5)
    publisher = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(args.seconds),
                                  str(args.rate), KEY], env=env)
    async def both() -> list[list[int]]:
        return list(await asyncio.gather(*(through_view(port, listen - 1.5, name)
                                           for name in SUBPROTOCOLS)))

    viewed = asyncio.run(both())
    publisher.wait(30)
    raw_latencies = json.loads(raw.communicate(timeout=30)[0])
    view.wait(30)
    raw_median, raw_p99 = summary(raw_latencies)
    counts = zip(SUBPROTOCOLS, viewed, strict=True)
    print(f"{len(raw_latencies)} messages to raw Zenoh; through the view: "
          + ", ".join(f"{len(v)} to the {n} client" for n, v in counts))
    print(f"raw Zenoh, put to callback: median {raw_median:.0f} us, p99 {raw_p99:.0f} us")
    for name, latencies in zip(SUBPROTOCOLS, viewed, strict=True):
        median, p99 = summary(latencies)
        print(f"zccm view, {name}, put to WebSocket frame: median {median:.0f} us, "
              f"p99 {p99:.0f} us; ratio to raw: median {median / raw_median:.2f}, "
              f"p99 {p99 / raw_p99:.2f}")


if __name__ == "__main__":
    main()
