"""Launch time: from `zccm launch` to every instance of a 7-instance, 2-node plan active.

    python tools/bench/launch_time.py [--runs N]

Reports the launcher's own figure (containers started, instances configured and
activated, in dependency order) and the whole command's wall time including Python start
and shutdown, as median and max over the runs.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PLAN = Path(__file__).resolve().parent / "seven_plan.yaml"
ACTIVE = re.compile(r"(\d+) instances active on .* in ([0-9.]+) s")


def one_run(port: int) -> tuple[float, float]:
    env = dict(os.environ, ZCCM_PORT=str(port))
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        result = subprocess.run([sys.executable, "-m", "zccm", "launch", str(PLAN), "--out", out,
                                 "--duration", "0"], env=env, capture_output=True, text=True,
                                timeout=60)
        wall = time.perf_counter() - started
    found = ACTIVE.search(result.stderr)
    if result.returncode != 0 or not found or found.group(1) != "7":
        raise RuntimeError(f"launch failed:\n{result.stderr}")
    return float(found.group(2)), wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=10)
    args = parser.parse_args()
    runs = [one_run(17600 + i) for i in range(args.runs)]
    active = [a for a, _ in runs]
    wall = [w for _, w in runs]
    print(f"7 instances, 2 nodes, {args.runs} runs")
    print(f"launch to all active: median {statistics.median(active):.2f} s,"
          f" max {max(active):.2f} s")
    print(f"whole command (start, bring up, shut down): median {statistics.median(wall):.2f} s,"
          f" max {max(wall):.2f} s")


if __name__ == "__main__":
    main()
