"""Transport benchmark: zccm typed pub/sub and facet calls against raw eclipse-zenoh.

Both run in the same invocation, on the same machine, between two processes over loopback
TCP, with the same payload sizes and the same Zenoh settings (peer mode, congestion control
BLOCK so nothing is dropped). The raw baseline does the least a Python user must do: put
bytes, and in the subscriber callback take them out (``to_bytes``). zccm does what a
component does: typed push (envelope, sequence number, type in the encoding), executor hop,
decode and type check, handler call.

The shared-memory rows (``transport: shm``) compare zccm's frame path (zccm/runtime/shm.py) with raw
Zenoh shared memory doing the least it can: a provider with the same pool, one allocation and
one copy in per frame, ``to_bytes`` out. The other rows (``transport: network``) turn zccm's
pools off and leave Zenoh's defaults to both sides: Zenoh's own pool then carries payloads
from 3 KiB to 16 MiB (the 1 MiB and 1080p rows) and TCP the rest (tools/bench/frame_copy.py).

    python tools/bench/transport.py [--quick] [--load N] [--json FILE] [--router]

``--load N`` runs N processes spinning on the CPU beside the measurement (tools/under_load.py's
spinner: 20 ms busy, 5 ms asleep). ``--router`` puts a Zenoh router between the two processes
(both are then clients) for both raw and zccm. Prints throughput (messages/s, receiver side)
and one-way latency (half the median round trip of ping-pong) per payload, the facet round
trip, and each ratio zccm / raw; ``--json`` writes the same as rows (the call's row, transport
``query``, has no rates and its whole round trip as the latencies).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import multiprocessing
import os
import platform
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

import zenoh  # noqa: E402
from bench_components import BenchSink, BenchSource, Blob, Counter, Image, Pose  # noqa: E402
from under_load import spin  # noqa: E402
from zenoh import shm  # noqa: E402

from zccm.deploy.domain import Domain, open_session  # noqa: E402
from zccm.deploy.plan import load_plan  # noqa: E402
from zccm.model.lifecycle import Transition  # noqa: E402
from zccm.runtime.bindings import BLOB_DEPTH  # noqa: E402
from zccm.runtime.container import Container  # noqa: E402
from zccm.runtime.shm import reuse_freed_frames  # noqa: E402

PLAN = HERE / "transport_plan.yaml"
BLOCK = zenoh.CongestionControl.BLOCK
HD, FIVE_K = (1920, 1080), (5120, 2880)
IN_FLIGHT = BLOB_DEPTH + 2  # the pool zccm sizes for a frame source: the raw one gets as much
WAIT = shm.BlockOn(shm.GarbageCollect())  # a full pool: wait for the receiver to free a chunk


@dataclass(frozen=True)
class Case:
    label: str
    port: str  # the zccm port carrying it
    size: int  # payload bytes (0: the structured pose)
    count: int  # messages for throughput
    pings: int  # round trips for latency
    shm: bool = False  # both sides through shared memory
    frame: tuple[int, int] = HD
    tuned: bool = False  # the raw receiver also keeps freed frames for reuse, as zccm's does

    @property
    def transport(self) -> str:
        return "shm" if self.shm else "network"


def _frame(size: tuple[int, int], count: int, pings: int, shared: bool,
           tuned: bool = False) -> Case:
    label = f"frame {size[0]}x{size[1]}x3{' shm' if shared else ''}{', raw tuned' if tuned else ''}"
    return Case(label, "image", size[0] * size[1] * 3, count, pings, shared, size, tuned)


CASES = [
    Case("64 B", "blob", 64, 100_000, 2000),
    Case("1 KiB", "blob", 1024, 100_000, 2000),
    Case("1 MiB", "blob", 1 << 20, 2000, 300),
    _frame(HD, 300, 100, False),
    Case("pose (JSON struct)", "pose", 0, 100_000, 2000),
    _frame(FIVE_K, 100, 40, False),
    _frame(HD, 600, 100, True),
    _frame(FIVE_K, 200, 40, True),
    _frame(FIVE_K, 200, 40, True, tuned=True),
]


def message_for(case: Case, n: int = 0) -> Blob | Image | Pose:
    if case.port == "pose":
        return Pose(stamp=float(n), x=1.0, y=2.0, theta=0.5)
    data = os.urandom(case.size) if case.size <= 4096 else bytes(case.size)
    if case.port == "image":
        return Image(width=case.frame[0], height=case.frame[1], data=data)
    return Blob(data=data)


def bench_domain() -> Domain:
    """Peers on loopback, or clients of the router that ``--router`` started."""
    router = os.environ.get("ZCCM_BENCH_ROUTER")
    if router is None:
        return Domain()
    return Domain(mode="client", router=[router], embedded=False)


def container_domain(case: Case) -> Domain:
    """zccm's pools only where the row is a shared-memory one; the session is the same."""
    return Domain(shared_memory=case.shm)


def raw_payload(case: Case) -> bytes:
    if case.port == "pose":
        return Pose(stamp=0.0, x=1.0, y=2.0, theta=0.5).model_dump_json().encode()
    return bytes(case.size)


# -- the receiving process ---------------------------------------------------------------
def receiver(mode: str, case_index: int, expected: int, echo: bool) -> None:
    case = CASES[case_index]
    if (mode == "raw" and case.tuned) or (mode == "zccm" and case.port == "image"):
        reuse_freed_frames()  # before the session, as `zccm container` does for frame sinks
    session = open_session(bench_domain())
    counter = Counter()
    counter.expected = expected
    entities: list[object] = []
    container = None
    if mode == "raw":
        echo_pub = session.declare_publisher("bench/raw/echo", congestion_control=BLOCK)

        def on_sample(sample: zenoh.Sample) -> None:
            data = sample.payload.to_bytes()
            counter.arrive()
            if echo:
                echo_pub.put(data)

        def on_query(query: zenoh.Query) -> None:
            n = int(query.payload.to_bytes())
            query.reply(query.key_expr, str(n + 1).encode())

        entities += [session.declare_subscriber("bench/raw/data", on_sample),
                     session.declare_queryable("bench/raw/ping", on_query), echo_pub]
        probe_key = "bench/raw/echo"
    else:
        plan = load_plan(PLAN, overrides=[f"sink.echo={str(echo).lower()}"])
        container = Container(session, plan.part("rx"), Path("/tmp"),
                              domain=container_domain(case))
        runtime = container.runtimes["sink"]
        runtime.transition(Transition.CONFIGURE)
        sink: BenchSink = runtime.component  # type: ignore[assignment]
        sink.counter = counter
        runtime.transition(Transition.ACTIVATE)
        probe_key = f"zccm/bench/sink/{case.port}_echo"
    _await_match(session, probe_key)
    print("ready", flush=True)

    def report() -> None:
        counter.done.wait()
        print(json.dumps({"count": counter.count, "first": counter.first,
                          "last": counter.last}), flush=True)

    threading.Thread(target=report, daemon=True).start()
    sys.stdin.readline()  # stay until the sender is done with round trips and calls
    if container is not None:
        container.shutdown()
    session.close()


def _await_match(session: zenoh.Session, key: str, timeout: float = 10.0) -> None:
    probe = session.declare_publisher(key)
    deadline = time.monotonic() + timeout
    while not probe.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.01)
    probe.undeclare()


# -- the sending process -----------------------------------------------------------------
class Peer:
    """The receiving process of one measurement."""

    def __init__(self, mode: str, case_index: int, expected: int, echo: bool) -> None:
        self.process = subprocess.Popen(
            [sys.executable, __file__, "--receiver", mode, str(case_index), str(expected),
             "1" if echo else "0"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self.process.stdout is not None
        line = self.process.stdout.readline().strip()
        if line != "ready":
            raise RuntimeError(f"receiver failed to start: {line!r}")

    def result(self) -> dict[str, float]:
        assert self.process.stdout is not None
        return json.loads(self.process.stdout.readline())

    def close(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write("\n")
        self.process.stdin.flush()
        self.process.wait(30)


class Sender:
    def __init__(self, session: zenoh.Session, mode: str, case: Case) -> None:
        self.session = session
        self.mode = mode
        self.returned = threading.Event()
        if mode == "raw":
            self.publisher = session.declare_publisher("bench/raw/data", congestion_control=BLOCK)
            self.echo_sub = session.declare_subscriber("bench/raw/echo",
                                                       lambda s: self.returned.set())
            self.provider = (shm.ShmProvider.default_backend(case.size * IN_FLIGHT)
                             if case.shm else None)
        else:
            plan = load_plan(PLAN)
            self.container = Container(session, plan.part("tx"), Path("/tmp"),
                                       domain=container_domain(case))
            runtime = self.container.runtimes["source"]
            runtime.transition(Transition.CONFIGURE)
            runtime.transition(Transition.ACTIVATE)
            self.source: BenchSource = runtime.component  # type: ignore[assignment]
            self.returned = self.source.returned

    def wait_match(self, case: Case) -> None:
        key = "bench/raw/data" if self.mode == "raw" else f"zccm/bench/sink/{case.port}"
        _await_match(self.session, key)

    def sender(self, case: Case) -> Callable[[], None]:
        """One message's send, its payload or message made beforehand: what is timed is
        the transport, not making the message."""
        if self.mode == "raw" and self.provider is not None:
            payload, put, size, alloc = raw_payload(case), self.publisher.put, case.size, \
                self.provider.alloc

            def send_frame() -> None:
                chunk = alloc(size, WAIT)
                chunk[0:size] = payload
                put(chunk)
            return send_frame
        if self.mode == "raw":
            payload, put = raw_payload(case), self.publisher.put
            return lambda: put(payload)
        push, message = getattr(self.source, case.port).push, message_for(case)
        return lambda: push(message)

    def send(self, case: Case, count: int) -> None:
        send = self.sender(case)
        for _ in range(count):
            send()

    def round_trips(self, case: Case, count: int) -> list[float]:
        times, send, returned = [], self.sender(case), self.returned
        for _ in range(count):
            returned.clear()
            started = time.perf_counter()
            send()
            if not returned.wait(10):
                raise RuntimeError("echo lost")
            times.append(time.perf_counter() - started)
        return times

    def calls(self, count: int) -> list[float]:
        times = []
        for n in range(count):
            started = time.perf_counter()
            if self.mode == "raw":
                replies = list(self.session.get("bench/raw/ping", payload=str(n).encode(),
                                                timeout=5.0))
                assert int(replies[0].ok.payload.to_bytes()) == n + 1
            else:
                assert self.source.pinger.ping(n) == n + 1
            times.append(time.perf_counter() - started)
        return times

    def source_counters(self) -> dict[str, int]:
        return dataclasses.asdict(self.container.runtimes["source"].counters)

    def close(self) -> None:
        if self.mode == "raw":
            self.publisher.undeclare()
            self.echo_sub.undeclare()
        else:
            self.container.shutdown()


def measure(session: zenoh.Session, mode: str, index: int, scale: float) -> dict[str, float]:
    case = CASES[index]
    count = max(50, int(case.count * scale))
    pings = max(20, int(case.pings * scale))
    sender = Sender(session, mode, case)
    try:
        peer = Peer(mode, index, count, echo=False)
        sender.wait_match(case)
        sender.send(case, count)
        got = peer.result()
        peer.close()
        rate = (got["count"] - 1) / (got["last"] - got["first"])
        peer = Peer(mode, index, 10**12, echo=True)
        sender.wait_match(case)
        sender.round_trips(case, max(5, pings // 10))  # warm up
        rtt = statistics.median(sender.round_trips(case, pings))
        result = {"rate": rate, "latency_us": rtt / 2 * 1e6, "count": got["count"],
                  "expected": count}
        if mode == "zccm":
            counters = sender.source_counters()
            result |= {"shm_sent": counters["shm_sent"],
                       "shm_fallbacks": counters["shm_fallbacks"]}
        if index == 0:
            sender.calls(100)
            result["call_us"] = statistics.median(sender.calls(pings)) * 1e6
        peer.close()
    finally:
        sender.close()
    return result


def _median(runs: list[dict[str, float]]) -> dict[str, float]:
    return {key: statistics.median(run[key] for run in runs) for key in runs[0]}


def machine() -> str:
    cpu = "unknown cpu"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()},"
            f" eclipse-zenoh {_zenoh_version()}, {platform.system()} {platform.release()}")


def _zenoh_version() -> str:
    from importlib.metadata import version

    return version("eclipse-zenoh")


def rows_of(results: dict[str, dict[str, dict[str, float]]]) -> list[dict[str, object]]:
    """One row per payload, in the form a checking script reads."""
    rows: list[dict[str, object]] = []
    for case in CASES:
        if case.label not in results:
            continue
        raw, ours = results[case.label]["raw"], results[case.label]["zccm"]
        row: dict[str, object] = {
            "payload": case.label, "transport": case.transport, "bytes": case.size,
            "raw_rate": round(raw["rate"], 1), "zccm_rate": round(ours["rate"], 1),
            "rate_ratio": round(ours["rate"] / raw["rate"], 3),
            "raw_latency_us": round(raw["latency_us"], 1),
            "zccm_latency_us": round(ours["latency_us"], 1),
            "latency_ratio": round(ours["latency_us"] / raw["latency_us"], 3),
            "lost": {m: int(r["expected"] - r["count"]) for m, r in (("raw", raw),
                                                                    ("zccm", ours))}}
        if case.shm:
            row |= {"shm_sent": int(ours["shm_sent"]), "shm_fallbacks": int(ours["shm_fallbacks"])}
        rows.append(row)
    return rows


@contextlib.contextmanager
def spinners(count: int) -> Iterator[None]:
    stop = multiprocessing.Event()
    hogs = [multiprocessing.Process(target=spin, args=(stop,), daemon=True)
            for _ in range(count)]
    for hog in hogs:
        hog.start()
    try:
        yield
    finally:
        stop.set()
        for hog in hogs:
            hog.join(5)


@contextlib.contextmanager
def router(enabled: bool) -> Iterator[None]:
    """A zccm router on loopback for both raw and zccm, its endpoint in the environment the
    receiving processes inherit."""
    if not enabled:
        yield
        return
    endpoint = "tcp/127.0.0.1:17996"
    process = subprocess.Popen([sys.executable, "-m", "zccm", "router", "--listen", endpoint],
                               stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        line = process.stderr.readline()
        if "ready" not in line:
            raise RuntimeError(f"the router did not start: {line!r}")
        os.environ["ZCCM_BENCH_ROUTER"] = endpoint
        yield
    finally:
        os.environ.pop("ZCCM_BENCH_ROUTER", None)
        process.terminate()
        process.wait(10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="a tenth of the messages")
    parser.add_argument("--json", type=Path, help="also write the results here, as rows")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds (median)")
    parser.add_argument("--cases", nargs="*", help="only these payload labels")
    parser.add_argument("--load", type=int, default=0, help="CPU-spinning processes beside")
    parser.add_argument("--router", action="store_true", help="both through a Zenoh router")
    parser.add_argument("--receiver", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.receiver:
        mode, index, expected, echo = args.receiver
        receiver(mode, int(index), int(expected), echo == "1")
        return
    os.environ.setdefault("ZCCM_PORT", "17999")
    scale = 0.1 if args.quick else 0.5
    chosen = [i for i, c in enumerate(CASES) if not args.cases or c.label in args.cases]
    rounds: dict[str, dict[str, list[dict[str, float]]]] = {}
    with router(args.router), spinners(args.load):
        session = open_session(bench_domain())
        try:
            for index in chosen:
                label = CASES[index].label
                rounds[label] = {"raw": [], "zccm": []}
                for _ in range(args.rounds):  # alternate, so drifts of the machine hit both
                    for mode in ("raw", "zccm"):
                        rounds[label][mode].append(measure(session, mode, index, scale))
                print(f"measured {label}", file=sys.stderr, flush=True)
        finally:
            session.close()
    results = {label: {mode: _median(runs) for mode, runs in modes.items()}
               for label, modes in rounds.items()}
    rows = rows_of(results)
    conditions = (f"{args.load} spinning processes beside" if args.load else "no added load") \
        + (", through a router" if args.router else "")
    print(f"machine: {machine()}; {conditions}")
    print(f"{'payload':<24} {'raw msg/s':>11} {'zccm msg/s':>11} {'ratio':>6}   "
          f"{'raw 1-way us':>12} {'zccm 1-way us':>13} {'ratio':>6}")
    for row in rows:
        print(f"{row['payload']:<24} {row['raw_rate']:>11,.0f} {row['zccm_rate']:>11,.0f}"
              f" {row['rate_ratio']:>6.2f}   {row['raw_latency_us']:>12.1f}"
              f" {row['zccm_latency_us']:>13.1f} {row['latency_ratio']:>6.2f}")
        lost = [mode for mode, n in row["lost"].items() if n]  # type: ignore[union-attr]
        if lost:
            print(f"  lost messages in: {', '.join(lost)}")
        if "shm_sent" in row:
            print(f"  zccm through shared memory: {row['shm_sent']} frames, "
                  f"{row['shm_fallbacks']} fell back to the network")
    first = results.get(CASES[0].label)
    if first is not None:
        raw_us, ours_us = first["raw"]["call_us"], first["zccm"]["call_us"]
        rows.append({"payload": "call round trip", "transport": "query", "bytes": None,
                     "raw_rate": None, "zccm_rate": None, "rate_ratio": None,
                     "raw_latency_us": round(raw_us, 1), "zccm_latency_us": round(ours_us, 1),
                     "latency_ratio": round(ours_us / raw_us, 3)})
        print(f"{'call round trip':<24} raw query {raw_us:.1f} us, zccm facet"
              f" {ours_us:.1f} us, ratio {ours_us / raw_us:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"machine": machine(), "conditions": conditions,
                                         "rows": rows, "rounds": rounds}, indent=2))


if __name__ == "__main__":
    main()
