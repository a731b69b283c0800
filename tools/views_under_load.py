"""Whether `zccm list` and `zccm doctor` see every live instance on a loaded machine.

A thesis_h1 launch (paced, so it lives through the runs) shares the machine with processes
spinning on the CPU (tools/under_load.py); `list` and `doctor` are then run ``--runs``
times each, and every run that shows fewer instances than are live, or says nothing of
those missing, is counted.

    python tools/views_under_load.py [--runs N] [--hogs N]
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

from launching import ROOT
from under_load import spinning

PLAN = ROOT / "deployments" / "thesis_h1.yaml"
INSTANCES = 7


def zccm(*args: str, port: int) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "zccm", *args], cwd=ROOT, text=True,
                          env=dict(os.environ, ZCCM_PORT=str(port)), capture_output=True,
                          timeout=120)


def listed(port: int) -> tuple[int, float]:
    started = time.monotonic()
    out = zccm("list", port=port).stdout
    return sum(line.startswith("thesis-h1 ") for line in out.splitlines()), \
        time.monotonic() - started


def doctor(port: int) -> tuple[int, float]:
    started = time.monotonic()
    out = zccm("doctor", port=port).stdout
    found = re.search(r"live: (\d+) instances", out)
    return (int(found.group(1)) if found else -1), time.monotonic() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--hogs", type=int, default=2)
    args = parser.parse_args()
    port = 17700 + os.getpid() % 1000
    with spinning(args.hogs), tempfile.TemporaryDirectory() as scratch:
        launch = subprocess.Popen(
            [sys.executable, "-m", "zccm", "launch", str(PLAN), "--set", "clock.rate=0.5",
             "--out", scratch], cwd=ROOT, env=dict(os.environ, ZCCM_PORT=str(port)),
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            deadline = time.monotonic() + 120
            while listed(port)[0] < INSTANCES:
                if time.monotonic() > deadline:
                    sys.exit("the launch never came up")
            for name, view in (("list", listed), ("doctor", doctor)):
                seen = [view(port) for _ in range(args.runs)]
                short = sum(count != INSTANCES for count, _ in seen)
                slowest = max(wall for _, wall in seen)
                print(f"zccm {name}: {args.runs - short} of {args.runs} runs saw all "
                      f"{INSTANCES} live instances (slowest {slowest:.1f} s, load average "
                      f"{os.getloadavg()[0]:.1f})", flush=True)
        finally:
            os.killpg(launch.pid, signal.SIGINT)
            launch.wait(120)


if __name__ == "__main__":
    main()
