"""Peers-only against router topologies: links per process and one-way latency.

    python tools/bench/topology.py [--counts 2 4 8] [--seconds 5] [--rate 50]

N node processes open their sessions exactly as `zccm node` does (``domain.open_session``
with a domain file), on loopback, in three layouts:

- ``peers``: each node listens on its own port and connects to the first; gossip links
  every pair (the default of a domain without a router).
- ``peers+router``: the same peers, also connected to a `zccm router`.
- ``clients``: ``mode: client``, every node linked to the router only.

Every process publishes a 64-byte sample carrying its send time (``CLOCK_MONOTONIC``, which
all processes of one machine share) at RATE Hz and times everyone else's. Links are the
process's established TCP connections, read from /proc; latency is receipt time minus send
time. Ratios are against the peers-only layout of the same N, measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh

ROOT = Path(__file__).resolve().parents[2]
LAYOUTS = ("peers", "peers+router", "clients")
KEY = "bench/topology"
STAMP = struct.Struct("<qI")
PAYLOAD = 64


def established_tcp(pid: int | str = "self") -> int:
    """Established TCP connections of one process (its sockets' inodes matched in /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    count = 0
    for table in ("tcp", "tcp6"):
        path = Path(f"/proc/{pid}/net/{table}")
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "01" and fields[9] in inodes:  # 01: ESTABLISHED
                count += 1
    return count


def worker(domain_file: str, node: str, seconds: float, rate: float, settle: float) -> None:
    """One node process: publish stamped samples, time everyone else's."""
    from zccm.deploy.domain import load_domain, open_session

    session = open_session(load_domain(domain_file), node=node)
    latencies: list[float] = []
    lock = threading.Lock()
    measuring = threading.Event()

    own = f"{KEY}/{node}"

    def heard(sample: zenoh.Sample) -> None:
        if str(sample.key_expr) == own:  # a session hears its own puts, without the network
            return
        sent, _ = STAMP.unpack_from(sample.payload.to_bytes())
        if measuring.is_set():
            with lock:
                latencies.append((time.monotonic_ns() - sent) / 1e6)

    subscriber = session.declare_subscriber(f"{KEY}/*", heard)
    publisher = session.declare_publisher(own)
    padding = bytes(PAYLOAD - STAMP.size)
    period = 1.0 / rate
    start = time.monotonic()
    sequence = 0
    links = peers = routers = 0
    while (now := time.monotonic()) < start + settle + seconds:
        if now >= start + settle:
            measuring.set()
        if not links and now >= start + settle + seconds / 2:  # everyone is still there
            links = established_tcp()
            peers = len(list(session.info.peers_zid()))
            routers = len(list(session.info.routers_zid()))
        publisher.put(STAMP.pack(time.monotonic_ns(), sequence) + padding)
        sequence += 1
        time.sleep(max(0.0, start + sequence * period - time.monotonic()))
    measuring.clear()
    report = {"node": node, "links": links, "sent": sequence, "peers": peers,
              "routers": routers, "latencies_ms": latencies}
    subscriber.undeclare()
    publisher.undeclare()
    session.close()
    print(json.dumps(report), flush=True)


def domain_text(layout: str, count: int, base_port: int) -> str:
    router = f"tcp/127.0.0.1:{base_port}"
    lines = ["mode: client" if layout == "clients" else "mode: peer"]
    if layout != "peers":
        lines.append(f"router: [{router}]")
    lines.append("nodes:")
    first = f"tcp/127.0.0.1:{base_port + 1}"
    for i in range(count):
        if layout == "clients":
            lines.append(f"  n{i}: {{}}")
            continue
        listen = f"tcp/127.0.0.1:{base_port + 1 + i}"
        connect = f", connect: [{first}]" if i and layout == "peers" else ""
        lines.append(f"  n{i}: {{listen: [{listen}]{connect}}}")
    return "\n".join(lines) + "\n"


def finished(worker_process: subprocess.Popen[str], timeout: float) -> dict:
    out, err = worker_process.communicate(timeout=timeout)
    if worker_process.returncode != 0:
        raise RuntimeError(f"a node process failed:\n{err}")
    return json.loads(out)


def one_layout(layout: str, count: int, args: argparse.Namespace, base_port: int) -> dict:
    python = [sys.executable, "-m", "zccm"]
    with tempfile.TemporaryDirectory() as folder:
        domain = Path(folder) / "domain.yaml"
        domain.write_text(domain_text(layout, count, base_port))
        router = None
        router_links = None
        if layout != "peers":
            router = subprocess.Popen([*python, "router", "--domain", str(domain)], cwd=ROOT,
                                      stderr=subprocess.PIPE, text=True)
            assert router.stderr is not None
            line = router.stderr.readline()
            if "router ready" not in line:
                raise RuntimeError(f"router did not start: {line}")
        workers = [subprocess.Popen([sys.executable, __file__, "--worker", str(domain), f"n{i}",
                                     str(args.seconds), str(args.rate), str(args.settle)],
                                    cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True)
                   for i in range(count)]
        try:
            if router is not None:
                time.sleep(args.settle + args.seconds / 2)
                router_links = established_tcp(router.pid)
            reports = [finished(w, args.settle + args.seconds + 60) for w in workers]
        finally:
            for process in [*workers, *([router] if router else [])]:
                process.terminate()
                process.wait(10)
    latencies = sorted(x for r in reports for x in r["latencies_ms"])
    return {"layout": layout, "nodes": count,
            "sessions_per_node": statistics.median(r["peers"] + r["routers"] for r in reports),
            "tcp_per_node": statistics.median(r["links"] for r in reports),
            "router_links": router_links,
            "median_ms": statistics.median(latencies),
            "p99_ms": latencies[int(0.99 * (len(latencies) - 1))],
            "received": len(latencies)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[2, 4, 8])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--settle", type=float, default=2.0)
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--json", type=Path, help="also write every row to this file")
    parser.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        domain, node, seconds, rate, settle = args.worker
        worker(domain, node, float(seconds), float(rate), float(settle))
        return
    rows = []
    print(f"{'layout':<13} {'N':>2} {'sessions/node':>13} {'tcp/node':>8} {'router tcp':>10}"
          f" {'median ms':>9} {'p99 ms':>7} {'x peers':>7}")
    for count in args.counts:
        baseline = None
        for index, layout in enumerate(LAYOUTS):
            row = one_layout(layout, count, args, 17800 + 20 * index)
            baseline = baseline or row["median_ms"]
            row["ratio"] = row["median_ms"] / baseline
            rows.append(row)
            router = "-" if row["router_links"] is None else str(row["router_links"])
            print(f"{layout:<13} {count:>2} {row['sessions_per_node']:>13}"
                  f" {row['tcp_per_node']:>8} {router:>10}"
                  f" {row['median_ms']:>9.3f} {row['p99_ms']:>7.3f} {row['ratio']:>7.2f}",
                  flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
