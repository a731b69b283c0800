"""The multi-host figures of docs/results.md, on test hosts in network namespaces (needs root).

    python tools/multihost_runs.py [--out DIR] [--markdown FILE] [--only delay|outage]
                                   [--delays MS ...] [--clocks lockstep free-running]

Robot, station and operator hosts on a lab bridge (tools/netlab.py), node managers on robot
and station, `zccm launch --domain` on the operator host; the robot's link goes through the
user-space link emulator (tools/linkemu.py).
1. The camera plan (four starts) with 0, 30 +- 10 and 100 +- 10 ms one-way delay between the
   robot and everyone else, with the plan's lockstep clock and free-running: final distances
   and the mean observation age.
2. H1 with link outages of the robot host of 2, 4 and 8 s (lease 10 s) and of 15 s: what the
   launcher says and when, the exit code and the final distance.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from launching import ROOT, finish_table
from netlab import Lab

ZCCM = [sys.executable, "-m", "zccm"]


def hosts(lab: Lab, folder: Path, lease: float) -> Path:
    for name in ("robot", "station", "operator"):
        lab.host(name, emulated=name == "robot")
    robot, station = lab.hosts["robot"], lab.hosts["station"]
    domain = folder / "domain.yaml"
    domain.write_text(f"lease: {lease}\ninsecure: true\n"  # the lab's own network
                      f"nodes:\n  robot: {{listen: [tcp/{robot}:7447]}}\n"
                      f"  station: {{listen: [tcp/{station}:7447], connect: [tcp/{robot}:7447]}}\n")
    lab.wait_reachable("station", "robot")
    lab.wait_reachable("operator", "robot")
    for node in ("robot", "station"):
        manager = lab.start(node, [*ZCCM, "node", node, "--domain", str(domain)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        assert manager.stderr is not None
        while "ready" not in manager.stderr.readline():
            pass
        threading.Thread(target=manager.stderr.read, daemon=True).start()  # keep it drained
    return domain


def launch(lab: Lab, domain: Path, plan: Path, out: Path,
           during: list[tuple[float, str]] | None = None,
           extra: tuple[str, ...] = ()) -> tuple[int, list[tuple[float, str]], float]:
    """Exit code, the launcher's lines with their times after activation, and the wall time.
    ``during``: (seconds after activation, 'cut'|'restore') steps."""
    process = lab.start("operator", [*ZCCM, "launch", str(plan), "--domain", str(domain),
                                     "--out", str(out), *extra], cwd=ROOT,
                        stdout=subprocess.DEVNULL)
    lines: list[tuple[float, str]] = []
    active = threading.Event()
    started = time.monotonic()
    origin = [started]

    def read() -> None:
        assert process.stderr is not None
        for line in process.stderr:
            if "instances active" in line:
                origin[0] = time.monotonic()
                active.set()
            lines.append((time.monotonic(), line.rstrip()))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    if during:
        active.wait(120)
        for at, step in during:
            time.sleep(max(0.0, origin[0] + at - time.monotonic()))
            (lab.cut if step == "cut" else lab.restore)("robot")
    code = process.wait(3600)
    reader.join(5)
    return code, [(t - origin[0], text) for t, text in lines], time.monotonic() - started


CLOCKS = {"lockstep": (), "free-running": ("--set", "clock.lead=null")}


def delay_rows(out: Path, delays: list[int], clocks: list[str]) -> list[str]:
    rows = ["| one-way delay robot <-> station | clock | final distances (m) | success |"
            " mean observation age (s) | wall (s) |", "|---|---|---|---|---|---|"]
    for delay in delays:
        jitter = 10 if delay else 0
        for clock in clocks:
            with Lab(f"d{delay}{clock[0]}") as lab:
                folder = out / f"delay{delay}-{clock}"
                folder.mkdir(parents=True, exist_ok=True)
                domain = hosts(lab, folder, lease=10.0)
                lab.link("robot").command(f"delay {delay} {jitter}")
                code, _, wall = launch(lab, domain, ROOT / "deployments" / "thesis_camera.yaml",
                                       folder / "run", extra=CLOCKS[clock])
                report = json.loads((folder / "run" / "report.json").read_text())
                ages = [r["observation_age_s"] for r in report["runs"] if r["observation_age_s"]]
                distances = ", ".join(f"{r['final_distance']:.4f}" for r in report["runs"])
                rows.append(f"| {delay} +- {jitter} ms | {clock} | {distances} | "
                            f"{'yes' if report['success'] and code == 0 else 'no'} | "
                            f"{sum(ages) / len(ages):.3f} | {wall:.0f} |")
                print(rows[-1], flush=True)
    return rows


def outage_rows(out: Path) -> list[str]:
    rows = ["| outage of the robot host (lease 10 s) | exit | final distance (m) |"
            " what the launcher said, s after the cut |", "|---|---|---|---|"]
    for seconds in (0, 2, 4, 8, 15):
        with Lab(f"o{seconds}") as lab:
            folder = out / f"outage{seconds}"
            folder.mkdir(parents=True, exist_ok=True)
            domain = hosts(lab, folder, lease=10.0)
            steps = [(3.0, "cut"), (3.0 + seconds, "restore")] if seconds else None
            code, lines, _ = launch(lab, domain, ROOT / "deployments" / "thesis_h1.yaml",
                                    folder / "run", steps)
            said = [f"{t - 3.0:.1f}: {text}" for t, text in lines if "errors=" not in text
                    and any(w in text for w in ("unreachable", "ended", "cannot finish",
                                                "adopted", "error"))]
            report_file = folder / "run" / "report.json"
            distance = "-"
            if report_file.exists():
                report = json.loads(report_file.read_text())
                distance = ", ".join(f"{r['final_distance']:.4f}" for r in report["runs"])
            rows.append(f"| {seconds} s | {code} | {distance} | "
                        f"{'; '.join(said)[:400] or 'nothing'} |")
            print(rows[-1], flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "multihost")
    parser.add_argument("--markdown", type=Path)
    parser.add_argument("--only", choices=("delay", "outage"))
    parser.add_argument("--delays", type=int, nargs="+", default=[0, 30, 100], metavar="MS")
    parser.add_argument("--clocks", nargs="+", default=list(CLOCKS), choices=list(CLOCKS))
    args = parser.parse_args()
    # stopped with SIGTERM, the labs still remove their namespaces and end their processes
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    rows: list[str] = []
    if args.only in (None, "outage"):
        rows += [*outage_rows(args.out), ""]
    if args.only in (None, "delay"):
        rows += delay_rows(args.out, args.delays, args.clocks)
    finish_table(rows, args.markdown)


if __name__ == "__main__":
    main()
