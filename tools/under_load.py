"""The H1 experiment on a loaded machine, or any command beside CPU-bound work.

The H1 rows: with the clock's lead, and with the clock free. The lead rows run at the plan's
rate (max); a free clock needs a rate, and runs at 10x, the rate the plan had before it ran
unpaced. Without load, an H1 run is also measured as the baseline of the same invocation.

Processes that spin on the CPU (80 % duty, raised priority where allowed) share the machine
with the launch, as other jobs share a CI machine. With ``--beside``, the command after it
runs ``--times`` times in a row beside them, and each run's exit code and wall time is
printed (the suite under load: ``--times 3 --beside make test``); it stops at the first
failure.

    python tools/under_load.py [--runs N] [--hogs N] [--markdown FILE]
    python tools/under_load.py [--hogs N] [--times K] --beside COMMAND...
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from multiprocessing.synchronize import Event
from pathlib import Path

from launching import ROOT, finish_table, launch

PLAN = ROOT / "deployments" / "thesis_h1.yaml"


def spin(stop: Event) -> None:
    with contextlib.suppress(PermissionError):  # raised priority needs the right to it
        os.nice(-10)
    while not stop.is_set():
        busy_until = time.monotonic() + 0.02
        while time.monotonic() < busy_until:
            pass
        time.sleep(0.005)


@contextlib.contextmanager
def spinning(hogs: int) -> Iterator[None]:
    stop = multiprocessing.Event()
    spinners = [multiprocessing.Process(target=spin, args=(stop,)) for _ in range(hogs)]
    for spinner in spinners:
        spinner.start()
    try:
        yield
    finally:
        stop.set()
        for spinner in spinners:
            spinner.join()


def measure(lead: str, hogs: int, out: Path, port: int) -> tuple[float, float, float]:
    """(final distance, mean observation age, wall s) of one H1 launch with ``hogs`` spinners."""
    with spinning(hogs):
        rate = ["clock.rate=10"] if lead == "null" else []
        report, wall = launch(PLAN, [f"clock.lead={lead}", *rate], out, port)
    [run] = report["runs"]
    return run["final_distance"], run["observation_age_s"], wall


def beside(command: list[str], hogs: int, times: int) -> int:
    """Run ``command`` ``times`` times in a row beside ``hogs`` spinners."""
    with spinning(hogs):
        for k in range(1, times + 1):
            started = time.monotonic()
            code = subprocess.run(command).returncode
            print(f"under_load: run {k} of {times} beside {hogs} spinners: exit {code} in "
                  f"{time.monotonic() - started:.0f} s, load average "
                  f"{os.getloadavg()[0]:.1f}", flush=True)
            if code != 0:
                return code
    return 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--hogs", type=int, default=2)
    parser.add_argument("--markdown", type=Path)
    parser.add_argument("--times", type=int, default=1)
    parser.add_argument("--beside", nargs=argparse.REMAINDER, metavar="COMMAND")
    args = parser.parse_args()
    if args.beside:
        sys.exit(beside(args.beside, args.hogs, args.times))
    port = 17500 + os.getpid() % 1000
    rows = [("no load", "0.05", 0), (f"{args.hogs} spinners", "0.05", args.hogs),
            ("no load", "null", 0), (f"{args.hogs} spinners", "null", args.hogs)]
    lines = ["| machine | clock.lead | final distances (mm) | mean observation age (ms) |"
             " wall time (s) |", "|---|---|---|---|---:|"]
    with tempfile.TemporaryDirectory() as scratch:
        for label, lead, hogs in rows:
            results = [measure(lead, hogs, Path(scratch) / f"{lead}-{hogs}-{k}", port)
                       for k in range(args.runs)]
            distances = ", ".join(f"{d * 1000:.1f}" for d, _, _ in results)
            ages = ", ".join(f"{a * 1000:.0f}" for _, a, _ in results)
            wall = statistics.median(w for _, _, w in results)
            lines.append(f"| {label} | {lead} | {distances} | {ages} | {wall:.0f} |")
            print(lines[-1], flush=True)
    finish_table(lines, args.markdown)


if __name__ == "__main__":
    main()
