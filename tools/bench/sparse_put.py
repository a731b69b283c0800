"""What one put costs the thread that makes it, in a burst and one at a time between work.

    python tools/bench/sparse_put.py [--puts N] [--json]

Raw Zenoh, no zccm: a publisher in this process, a subscriber in another on loopback. The
put is timed alone, in three ways: back to back (the transport bench's case); with 0.5 ms
of Python work between puts (a simulation step's case: a few puts per step); and the same
with another thread of this process waking every 0.3 ms (a container's pumps and Zenoh
callbacks). A simulated step pays the second or third figure for each sample it puts.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time

import zenoh

KEY = "bench/sparse"
SUBSCRIBER = """
import sys, time, zenoh
config = zenoh.Config()
config.insert_json5("connect/endpoints", '["tcp/127.0.0.1:{port}"]')
config.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(config) as session:
    subscriber = session.declare_subscriber("{key}", lambda sample: None)
    sys.stdin.read()
"""


def timed_puts(publisher: zenoh.Publisher, count: int, work: float) -> float:
    """Mean µs a put holds the thread, with ``work`` s of busy Python between puts."""
    payload, spent = b"x" * 200, 0.0
    clock = time.perf_counter
    for _ in range(count):
        began = clock()
        publisher.put(payload)
        spent += clock() - began
        until = clock() + work
        while clock() < until:
            pass
    return spent / count * 1e6


def wake_often(stop: threading.Event) -> None:
    while not stop.is_set():
        time.sleep(0.0003)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--puts", type=int, default=5000)
    parser.add_argument("--port", type=int, default=17981)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    config = zenoh.Config()
    config.insert_json5("listen/endpoints", f'["tcp/127.0.0.1:{args.port}"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(config) as session:
        peer = subprocess.Popen([sys.executable, "-c", SUBSCRIBER.format(port=args.port,
                                                                         key=KEY)],
                                stdin=subprocess.PIPE)
        try:
            publisher = session.declare_publisher(
                KEY, congestion_control=zenoh.CongestionControl.BLOCK)
            deadline = time.monotonic() + 20
            while not publisher.matching_status.matching:
                if time.monotonic() > deadline:
                    raise SystemExit("the subscriber never connected")
                time.sleep(0.05)
            results = {"burst_us": timed_puts(publisher, args.puts, 0.0),
                       "between_work_us": timed_puts(publisher, args.puts, 0.0005)}
            stop = threading.Event()
            waker = threading.Thread(target=wake_often, args=(stop,))
            waker.start()
            try:
                results["between_work_with_a_waking_thread_us"] = timed_puts(
                    publisher, args.puts, 0.0005)
            finally:
                stop.set()
                waker.join()
        finally:
            assert peer.stdin is not None
            peer.stdin.close()
            peer.wait(10)
    results["load"] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(results, indent=2))
        return
    print(f"a put, back to back: {results['burst_us']:.1f} µs")
    print(f"a put between 0.5 ms of work: {results['between_work_us']:.1f} µs")
    print("the same, another thread waking every 0.3 ms:"
          f" {results['between_work_with_a_waking_thread_us']:.1f} µs")


if __name__ == "__main__":
    main()
