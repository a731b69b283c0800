"""The live view's other direction: a Foxglove client's publish to the sink it names, against
a raw Zenoh put.

    python tools/bench/view_publish.py [--count N] [--rate HZ] [--teleop]

`zccm launch tests/plans/services.yaml --view` runs; a Zenoh subscriber in a process of its
own listens on the listener's sink key, as the robot's container listens on its command
sink. In the same run: a raw Zenoh publisher puts ``--count`` messages carrying their wall
time on that key (the baseline), then a WebSocket client offering the protocol's older name,
as Lichtblick does, advertises a channel on the key and publishes as many, as Foxglove's
Publish and Teleop panels do. The subscriber reads the machine's wall clock; the bench
prints the median and p99 of each and their ratio.

``--teleop``: Foxglove's Teleop panel instead, against a robot: tests/plans/watchdog.yaml's
PioneerSim, the client publishing geometry_msgs/Twist on ``/cmd_vel`` (Teleop's default),
which the view turns into the robot's VelocityCommand on ``pioneer.command``; the baseline
is a raw put of that command on the same key. Each Twist's forward speed numbers it, so the
listener matches commands to the client's send times.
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
COMMAND_KEY = "zccm/watchdog/pioneer/command"
LISTEN = r'''
import json, sys, time
from zccm.deploy.domain import load_domain, open_session
arrivals = []
session = open_session(load_domain(None))

def heard(sample):
    message = json.loads(sample.payload.to_bytes())
    if "text" in message:
        arrivals.append((message["text"], time.time_ns()))
    elif message.get("sender") in ("foxglove", "raw"):  # not the plan's own commander
        arrivals.append((f"{message['sender']} {round(message['u1'] * 1e4)}", time.time_ns()))

session.declare_subscriber(sys.argv[2], heard)
print("listening", flush=True)
time.sleep(float(sys.argv[1]))
print(json.dumps(arrivals))
session.close()
'''
RAW = r'''
import json, sys, time
from zccm.deploy.domain import load_domain, open_session
session = open_session(load_domain(None))
teleop = sys.argv[4] == "teleop"
publisher = session.declare_publisher(sys.argv[1], encoding="application/json;" + (
    "thesis.VelocityCommand" if teleop else "demo_components.Count"))
time.sleep(1.0)
sent = []
for n in range(int(sys.argv[2])):
    sent.append(time.time_ns())
    publisher.put(json.dumps({"stamp": 0.0, "u1": (n + 1) * 1e-4, "u2": 0.0, "sender": "raw"}
                             if teleop else {"n": n, "text": f"raw {sent[-1]}"}))
    time.sleep(1 / float(sys.argv[3]))
print(json.dumps(sent))
session.close()
'''


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def publish(port: int, count: int, rate: float, *, teleop: bool) -> list[int]:
    """The client's sends; their wall times (with --teleop, numbered by forward speed)."""
    sent = []
    async with websockets.connect(f"ws://127.0.0.1:{port}",
                                  subprotocols=["foxglove.websocket.v1"]) as ws:
        await ws.send(json.dumps({"op": "advertise", "channels": [
            {"id": 1, "topic": "/cmd_vel" if teleop else KEY, "encoding": "json",
             "schemaName": "geometry_msgs/Twist" if teleop else "demo_components.Count"}]}))
        await asyncio.sleep(1.0)
        for n in range(count):
            sent.append(time.time_ns())
            message = ({"linear": {"x": (n + 1) * 1e-4, "y": 0.0, "z": 0.0},
                        "angular": {"x": 0.0, "y": 0.0, "z": 0.0}} if teleop
                       else {"n": n, "text": f"view {sent[-1]}"})
            await ws.send(struct.pack("<BI", 1, 1) + json.dumps(message).encode())
            await asyncio.sleep(1 / rate)
        await asyncio.sleep(1.0)
    return sent


def latencies(arrivals: list[tuple[str, int]], source: str,
              sent: list[int] | None = None) -> list[int]:
    """Arrival minus send: the send time in the message, or (numbered commands) in ``sent``."""
    if sent is not None:
        return [arrived - sent[int(text.split()[1]) - 1] for text, arrived in arrivals
                if text.startswith(source + " ")]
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
    parser.add_argument("--teleop", action="store_true",
                        help="Teleop's Twist on /cmd_vel to a robot's command")
    args = parser.parse_args()
    plan, key = ("watchdog.yaml", COMMAND_KEY) if args.teleop else ("services.yaml", KEY)
    env = dict(os.environ, ZCCM_PORT=os.environ.get("ZCCM_PORT", "18781"))
    port = free_port()
    seconds = 2 * args.count / args.rate + 12
    launch = subprocess.Popen([sys.executable, "-m", "zccm", "launch",
                               str(ROOT / "tests" / "plans" / plan), "--view",
                               "--view-port", str(port), "--duration", str(seconds + 10),
                               "--out", str(ROOT / "out" / "bench_view_publish")],
                              env=env, cwd=ROOT, stderr=subprocess.DEVNULL)
    listener = subprocess.Popen([sys.executable, "-c", LISTEN, str(seconds), key], env=env,
                                cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert listener.stdout is not None and listener.stdout.readline() == "listening\n"
        time.sleep(5.0)  # the launch's instances and view up
        mode = "teleop" if args.teleop else "publish"
        raw_sent = json.loads(subprocess.run(
            [sys.executable, "-c", RAW, key, str(args.count), str(args.rate), mode], env=env,
            cwd=ROOT, check=True, capture_output=True, text=True).stdout)
        view_sent = asyncio.run(publish(port, args.count, args.rate, teleop=args.teleop))
        arrivals = json.loads(listener.communicate(timeout=seconds + 30)[0].splitlines()[-1])
    finally:
        launch.terminate()
        launch.wait(60)
    if args.teleop:
        raw, view = (latencies(arrivals, "raw", raw_sent),
                     latencies(arrivals, "foxglove", view_sent))
    else:
        raw, view = latencies(arrivals, "raw"), latencies(arrivals, "view")
    raw_median, raw_p99 = summary(raw)
    view_median, view_p99 = summary(view)
    print(f"{len(raw)} of {args.count} raw puts and {len(view)} of {args.count} client "
          "publishes arrived")
    what = "Teleop Twist on /cmd_vel to the robot's command" if args.teleop else \
        "Foxglove client publish to the sink's key"
    print(f"raw Zenoh put to the sink's key:        median {raw_median:.0f} us, "
          f"p99 {raw_p99:.0f} us")
    print(f"{what}: median {view_median:.0f} us, p99 {view_p99:.0f} us")
    print(f"ratio: median {view_median / raw_median:.2f}, p99 {view_p99 / raw_p99:.2f}")


if __name__ == "__main__":
    main()
