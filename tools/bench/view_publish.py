"""The live view's other direction: a Foxglove client's publish to the sink it names, against
a raw Zenoh put.

    python tools/bench/view_publish.py [--count N] [--rate HZ]

`zccm launch tests/plans/services.yaml --view` runs; a Zenoh subscriber in a process of its
own listens on the listener's sink key, as the robot's container listens on its command
sink. In the same run: a raw Zenoh publisher puts ``--count`` messages carrying their wall
time on that key (the baseline), then a WebSocket client offering the protocol's older name,
as Lichtblick does, advertises a channel on the key and publishes as many, as Foxglove's
Publish and Teleop panels do. The subscriber reads the machine's wall clock; the bench
prints the median and p99 of each and their ratio.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import struct
import subprocess
import sys
import time
from pathlib import Path

import websockets

ROOT = Path(__file__).resolve().parent.parent.parent
KEY = "zccm/services/listener/count"
LISTEN = r'''
import json, sys, time
from zccm.deploy.domain import load_domain, open_session
arrivals = []
session = open_session(load_domain(None))
session.declare_subscriber(sys.argv[2], lambda s: arrivals.append(
    (json.loads(s.payload.to_bytes())["text"], time.time_ns())))
print("listening", flush=True)
time.sleep(float(sys.argv[1]))
print(json.dumps(arrivals))
session.close()
'''
RAW = r'''
import json, sys, time
from zccm.deploy.domain import load_domain, open_session
session = open_session(load_domain(None))
publisher = session.declare_publisher(
    sys.argv[1], encoding="application/json;demo_components.Count")
time.sleep(1.0)
for n in range(int(sys.argv[2])):
    publisher.put(json.dumps({"n": n, "text": f"raw {time.time_ns()}"}))
    time.sleep(1 / float(sys.argv[3]))
session.close()
'''


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def publish(port: int, count: int, rate: float) -> None:
    async with websockets.connect(f"ws://127.0.0.1:{port}",
                                  subprotocols=["foxglove.websocket.v1"]) as ws:
        await ws.send(json.dumps({"op": "advertise", "channels": [
            {"id": 1, "topic": KEY, "encoding": "json",
             "schemaName": "demo_components.Count"}]}))
        await asyncio.sleep(1.0)
        for n in range(count):
            message = {"n": n, "text": f"view {time.time_ns()}"}
            await ws.send(struct.pack("<BI", 1, 1) + json.dumps(message).encode())
            await asyncio.sleep(1 / rate)
        await asyncio.sleep(1.0)


def latencies(arrivals: list[tuple[str, int]], source: str) -> list[int]:
    return [arrived - int(text.split()[1]) for text, arrived in arrivals
            if text.startswith(source + " ")]


def summary(values: list[int]) -> tuple[float, float]:
    ordered = sorted(values)
    return (statistics.median(ordered) / 1e3,
            ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))] / 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--rate", type=float, default=20.0)
    args = parser.parse_args()
    env = dict(os.environ, ZCCM_PORT=os.environ.get("ZCCM_PORT", "18781"))
    port = free_port()
    seconds = 2 * args.count / args.rate + 12
    launch = subprocess.Popen([sys.executable, "-m", "zccm", "launch",
                               str(ROOT / "tests" / "plans" / "services.yaml"), "--view",
                               "--view-port", str(port), "--duration", str(seconds + 10),
                               "--out", str(ROOT / "out" / "bench_view_publish")],
                              env=env, cwd=ROOT, stderr=subprocess.DEVNULL)
    listener = subprocess.Popen([sys.executable, "-c", LISTEN, str(seconds), KEY], env=env,
                                cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert listener.stdout is not None and listener.stdout.readline() == "listening\n"
        time.sleep(5.0)  # the launch's instances and view up
        subprocess.run([sys.executable, "-c", RAW, KEY, str(args.count), str(args.rate)],
                       env=env, cwd=ROOT, check=True)
        asyncio.run(publish(port, args.count, args.rate))
        arrivals = json.loads(listener.communicate(timeout=seconds + 30)[0].splitlines()[-1])
    finally:
        launch.terminate()
        launch.wait(60)
    raw, view = latencies(arrivals, "raw"), latencies(arrivals, "view")
    raw_median, raw_p99 = summary(raw)
    view_median, view_p99 = summary(view)
    print(f"{len(raw)} of {args.count} raw puts and {len(view)} of {args.count} client "
          "publishes arrived")
    print(f"raw Zenoh put to the sink's key:        median {raw_median:.0f} us, "
          f"p99 {raw_p99:.0f} us")
    print(f"Foxglove client publish to the sink's key: median {view_median:.0f} us, "
          f"p99 {view_p99:.0f} us")
    print(f"ratio: median {view_median / raw_median:.2f}, p99 {view_p99 / raw_p99:.2f}")


if __name__ == "__main__":
    main()
