"""How long a message waits when it is pushed in a burst: batches on against batches off.

Two processes of one host over loopback TCP (tools/bench/transport_plan.yaml): the source
pushes bursts of poses back to back, each stamped with the wall time of its push, and
sleeps 20 ms between bursts; the sink notes each pose's age on arrival (the two processes
share the clock). A burst is pushed either in a step of the instance (an item of its worker,
as a handler or a timer pushes: its batch goes when the step ends) or from a thread of its
own (as a ``run()`` script pushes: its batch goes by the container's flusher). Rounds
alternate batches on and off (``batching`` of the domain), so drifts of the machine hit both.

    python tools/bench/burst_latency.py [--bursts 40] [--rounds 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from bench_components import BenchSink, BenchSource, Pose  # noqa: E402
from transport import machine  # noqa: E402

from zccm.deploy.domain import Domain, open_session  # noqa: E402
from zccm.deploy.plan import load_plan  # noqa: E402
from zccm.model.lifecycle import Transition  # noqa: E402
from zccm.runtime.container import Container  # noqa: E402

PLAN = HERE / "transport_plan.yaml"
SIZES = (1, 10, 100, 1000)


def receiver(batching: bool) -> None:
    session = open_session(Domain())
    container = Container(session, load_plan(PLAN).part("rx"), Path("/tmp"),
                          domain=Domain(batching=batching))
    runtime = container.runtimes["sink"]
    runtime.transition(Transition.CONFIGURE)
    runtime.transition(Transition.ACTIVATE)
    sink: BenchSink = runtime.component  # type: ignore[assignment]
    sink.ages = []
    print("ready", flush=True)
    sys.stdin.readline()  # the sender is done
    time.sleep(0.2)
    print(json.dumps(sink.ages), flush=True)
    container.shutdown()
    session.close()


def measure(session: object, batching: bool, size: int, bursts: int,
            in_step: bool) -> dict[str, float]:
    peer = subprocess.Popen([sys.executable, __file__, "--receiver", str(int(batching))],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert peer.stdin is not None and peer.stdout is not None
    container = Container(session, load_plan(PLAN).part("tx"), Path("/tmp"),  # type: ignore[arg-type]
                          domain=Domain(batching=batching))
    try:
        if peer.stdout.readline().strip() != "ready":
            raise RuntimeError("the receiver did not start")
        runtime = container.runtimes["source"]
        runtime.transition(Transition.CONFIGURE)
        runtime.transition(Transition.ACTIVATE)
        source: BenchSource = runtime.component  # type: ignore[assignment]
        time.sleep(0.5)  # the sink's subscription reaches the source
        push = source.pose.push

        def burst() -> None:
            for _ in range(size):
                push(Pose(stamp=time.time(), x=1.0, y=2.0, theta=0.5))

        for _ in range(bursts):
            if in_step:
                runtime.executor.submit(burst)
            else:
                burst()
            time.sleep(0.02)
        batches = runtime.counters.batches
        peer.stdin.write("\n")
        peer.stdin.flush()
        ages = sorted(json.loads(peer.stdout.readline()))
        peer.wait(30)
    finally:
        container.shutdown()
        if peer.poll() is None:
            peer.kill()
    if len(ages) != size * bursts:
        raise RuntimeError(f"{size * bursts - len(ages)} poses lost")
    return {"median_us": statistics.median(ages) * 1e6,
            "p99_us": ages[int(0.99 * (len(ages) - 1))] * 1e6, "max_us": ages[-1] * 1e6,
            "batches": batches}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bursts", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--receiver", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.receiver is not None:
        receiver(args.receiver == "1")
        return
    os.environ.setdefault("ZCCM_PORT", "17997")
    session = open_session(Domain())
    rows = []
    try:
        for size, in_step in [(size, where) for where in (True, False) for size in SIZES]:
            runs: dict[bool, list[dict[str, float]]] = {True: [], False: []}
            for _ in range(args.rounds):
                for batching in (True, False):
                    runs[batching].append(measure(session, batching, size, args.bursts,
                                                  in_step))
            row: dict[str, object] = {"burst": size, "pushed": "step" if in_step else "thread"}
            for batching, label in ((True, "batches"), (False, "alone")):
                for key in ("median_us", "p99_us", "max_us", "batches"):
                    row[f"{label}_{key}"] = round(statistics.median(
                        run[key] for run in runs[batching]), 1)
            rows.append(row)
            print(f"measured bursts of {size}, {row['pushed']}", file=sys.stderr, flush=True)
    finally:
        session.close()
    print(f"machine: {machine()}")
    print(f"{'burst':>6} {'from':>6} | {'batches: median':>15} {'p99':>8} {'max':>8}"
          f" {'samples':>8} | "
          f"{'alone: median':>13} {'p99':>8} {'max':>8}   (age on arrival, us)")
    for row in rows:
        print(f"{row['burst']:>6} {row['pushed']:>6} | {row['batches_median_us']:>15,.0f}"
              f" {row['batches_p99_us']:>8,.0f} {row['batches_max_us']:>8,.0f}"
              f" {row['batches_batches']:>8,.0f} | "
              f"{row['alone_median_us']:>13,.0f} {row['alone_p99_us']:>8,.0f}"
              f" {row['alone_max_us']:>8,.0f}")
    if args.json:
        args.json.write_text(json.dumps({"machine": machine(), "bursts": args.bursts,
                                         "rounds": args.rounds, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
