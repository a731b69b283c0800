"""Scale: launch time, CPU and message rates of fleets of simulated robots.

    python tools/bench/scale.py [--sizes 6 20 40 50] [--seconds S] [--json FILE]

Each plan is a fleet of PioneerSim + Odometry pairs (each robot's ticks to its odometry, the
pose published too), spread over ``nodes = max(1, instances // 10)`` nodes, the deployment
clock at 1x driven by the first robot: 6, 20, 40 (20 robots) and 50 instances (on 5 nodes)
by default.
Each runs ``--seconds`` of wall time after all are active. Reported per size: launch to all
active (the launcher's own figure), CPU seconds per instance per second of the run (all
processes of the launch, from the kernel's rusage of the children), the messages every
instance sent and received per second (launch.json's counters), and each odometry's rate of
estimates against the 100 Hz its robot ticks at: the baseline, in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ACTIVE = re.compile(r"(\d+) instances active on .* in ([0-9.]+) s")
TICK_HZ = 100.0  # PioneerSim's 0.01 s step


def fleet(instances: int) -> str:
    robots = instances // 2
    nodes = max(1, instances // 10)
    lines = [f"name: fleet{instances}", "clock: {source: robot0, rate: 1, step: 0.01}",
             "instances:"]
    for k in range(robots):
        node = f"n{k % nodes}"
        lines.append(f"  robot{k}: {{type: PioneerSim, node: {node}}}")
        lines.append(f"  odometry{k}: {{type: Odometry, node: {node}}}")
    lines.append("connections:")
    lines += [f"  - {{from: robot{k}.ticks, to: odometry{k}.ticks}}" for k in range(robots)]
    return "\n".join(lines) + "\n"


def one(instances: int, seconds: float, port: int) -> dict[str, float]:
    env = dict(os.environ, ZCCM_PORT=str(port))
    with tempfile.TemporaryDirectory() as scratch:
        plan = Path(scratch) / "fleet.yaml"
        plan.write_text(fleet(instances))
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        result = subprocess.run([sys.executable, "-m", "zccm", "launch", str(plan), "--out",
                                 scratch, "--duration", str(seconds)], env=env,
                                capture_output=True, text=True, timeout=600)
        wall = time.perf_counter() - started
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        found = ACTIVE.search(result.stderr)
        if not found or int(found.group(1)) != 2 * (instances // 2):
            raise SystemExit(f"fleet of {instances} did not come up:\n{result.stderr[-3000:]}")
        launched = json.loads((Path(scratch) / "launch.json").read_text())["instances"]
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    sent = sum(i["counters"]["sent"] for i in launched.values())
    received = sum(i["counters"]["received"] for i in launched.values())
    rates = [i["counters"]["sent"] / seconds for n, i in launched.items()
             if n.startswith("odometry")]
    return {"instances": 2 * (instances // 2), "nodes": max(1, instances // 10),
            "active_s": float(found.group(2)), "wall_s": wall,
            "cpu_per_instance": cpu / wall / instances, "sent_per_s": sent / seconds,
            "received_per_s": received / seconds,
            "odometry_hz_median": statistics.median(rates), "odometry_hz_min": min(rates)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[6, 20, 40, 50],
                        help="instances (robots are pairs: an odd size rounds down)")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = [one(n, args.seconds, 18800 + k) for k, n in enumerate(args.sizes)]
    print("| instances | nodes | launch to all active (s) | CPU s per instance per s |"
          f" sent / s | received / s | odometry Hz median (min), of {TICK_HZ:g} |")
    print("|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        print(f"| {r['instances']} | {r['nodes']} | {r['active_s']:.2f} |"
              f" {r['cpu_per_instance']:.3f} | {r['sent_per_s']:.0f} |"
              f" {r['received_per_s']:.0f} | {r['odometry_hz_median']:.1f}"
              f" ({r['odometry_hz_min']:.1f}) |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
