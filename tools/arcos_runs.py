"""The ARCOS figures of docs/results.md: H1 straight on PioneerSim, through the `Pioneer` driver
talking ARCOS to `ArcosSim`, and through the driver against a simulator listening as MobileSim
would (`ArcosSim` of deployments/arcos_sim.yaml standing in at wall speed).

    python tools/arcos_runs.py [--repeat N] [--only arcos|stand-in] [--markdown FILE]
    python tools/arcos_runs.py --simulator tcp/127.0.0.1:8101 [--repeat N]

Each row is one real `zccm launch` on TCP ports of its own; what it costs to go through the
protocol (100 ms SIPs, whole mm/s and deg/s, the robot's own time) is the difference to the
first row. ``--simulator`` runs thesis_h1_mobilesim.yaml against a simulator already
listening there (MobileSim, AMRISim; started and ended by whoever runs this).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from launching import ROOT, finish_table, launch

DEPLOYMENTS = ROOT / "deployments"
ROWS = [
    ("PioneerSim, no protocol", "thesis_h1.yaml", []),
    ("Pioneer driver -> ArcosSim over TCP (10 ms firmware cycle)", "thesis_h1_arcos.yaml",
     []),
    ("the same, ArcosSim stepping every 100 ms as Stage, MobileSim and AMRISim",
     "thesis_h1_arcos.yaml", ["robot.cycle=0.1"]),
    ("the same as the first, SIPs every 20 ms", "thesis_h1_arcos.yaml",
     ["robot.sip_period=0.02"]),
    ("the same as the first, controller without odometry", "thesis_h1_arcos.yaml",
     ["controller.use_capture_stamp=false"]),
    ("the same as the first, controller continuous (`controller.step=null`)",
     "thesis_h1_arcos.yaml", ["controller.step=null"]),
]


# (label, the stand-in's settings, the plan's)
STAND_INS = [
    ("Pioneer driver -> a simulator on :8101 (wall clock), P3-DX ramps raised by SETA/SETRA "
     "to the simulator's tops (2000 mm/s^2, 500 deg/s^2); moves of whole cycles, stepping "
     "controller",
     [], []),
    ("the same, a P3-DX's own ramps (300 mm/s^2, 100 deg/s^2: no SETA/SETRA)", [],
     ["pioneer.acceleration=null", "pioneer.rotational_acceleration=null"]),
    ("the same as the first, moves sent as they are (`pioneer.motion=direct`)", [],
     ["pioneer.motion=direct"]),
    ("the same as the first, controller continuous (`controller.step=null`)", [],
     ["controller.step=null"]),
    ("a simulator without ramps, moves sent as they are, controller continuous",
     ["robot.acceleration=1000000", "robot.rotational_acceleration=1000000"],
     ["pioneer.acceleration=null", "pioneer.rotational_acceleration=null",
      "pioneer.motion=direct", "controller.step=null"]),
    ("a simulator as AMRISim: 100 ms steps, ramps uncapped, whole-degree headings",
     ["robot.cycle=0.1", "robot.cap_ramps=false", "robot.whole_degrees=true"], []),
]
ARCOS_PORT = 18300  # and up: the TCP port of each row's ArcosSim


def stand_in(port: int, tcp: int, overrides: list[str]) -> subprocess.Popen[str]:
    """deployments/arcos_sim.yaml on 127.0.0.1:``tcp``, in a domain of its own."""
    settings = [item for o in ["robot.serial=null", f"robot.listen=tcp/127.0.0.1:{tcp}",
                               *overrides] for item in ("--set", o)]
    process = subprocess.Popen([sys.executable, "-m", "zccm", "launch",
                                str(DEPLOYMENTS / "arcos_sim.yaml"), "--out",
                                tempfile.mkdtemp(), *settings],
                               env=dict(os.environ, ZCCM_PORT=str(port)), text=True,
                               stderr=subprocess.PIPE, start_new_session=True)
    assert process.stderr is not None
    said = []
    for line in process.stderr:
        said.append(line)
        if "instances active" in line:
            threading.Thread(target=process.stderr.read, daemon=True).start()  # drained
            return process
    raise RuntimeError(f"deployments/arcos_sim.yaml did not come up:\n{''.join(said)}")


def row(label: str, report: dict, wall: float) -> str:
    run = report["runs"][0]
    fit = report.get("fit") or {}
    observations = report.get("observations", {}).get("total", "-")
    return (f"| {label} | {run['final_distance'] * 1000:.1f} | "
            f"{fit.get('max_error', float('nan')):.4f} | {observations} | "
            f"{'yes' if report['success'] else 'no'} | {wall:.0f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=1, help="runs of each row")
    parser.add_argument("--markdown", type=Path)
    parser.add_argument("--only", choices=("arcos", "stand-in"), help="one half of the rows")
    parser.add_argument("--stand-in", type=int, choices=range(len(STAND_INS)),
                        help="only this stand-in row")
    parser.add_argument("--row", type=int, choices=range(len(ROWS)), help="only this row")
    parser.add_argument("--simulator", help="the address of a simulator already listening")
    args = parser.parse_args()
    lines = ["| H1 | final distance (mm) | fit max error | observations | success | wall (s) |",
             "|---|---|---|---|---|---|"]
    if args.simulator:
        with tempfile.TemporaryDirectory() as folder:
            for attempt in range(args.repeat):
                report, wall = launch(DEPLOYMENTS / "thesis_h1_mobilesim.yaml",
                                      [f"pioneer.address={args.simulator}"],
                                      Path(folder) / str(attempt), 17690 + attempt,
                                      timeout=3600)
                lines.append(row(f"the driver -> {args.simulator}", report, wall))
                print(lines[-1], flush=True)
        finish_table(lines, args.markdown)
        return
    with tempfile.TemporaryDirectory() as folder:
        for index, (label, plan, overrides) in enumerate(ROWS if args.only != "stand-in"
                                                          else []):
            if args.row is not None and index != args.row:
                continue
            for attempt in range(args.repeat):
                out = Path(folder) / f"{index}-{attempt}"
                tcp = ARCOS_PORT + 10 * index + attempt
                ports = ([f"robot.listen=tcp/127.0.0.1:{tcp}",
                          f"pioneer.address=tcp/127.0.0.1:{tcp}"]
                         if plan == "thesis_h1_arcos.yaml" else [])
                report, wall = launch(DEPLOYMENTS / plan, [*overrides, *ports], out,
                                      17700 + 10 * index + attempt)
                lines.append(row(label, report, wall))
                print(lines[-1], flush=True)
        for index, (label, overrides, settings) in enumerate(STAND_INS if args.only != "arcos"
                                                             else []):
            if args.stand_in is not None and index != args.stand_in:
                continue
            for attempt in range(args.repeat):
                port = 17760 + 10 * index + 2 * attempt
                tcp = ARCOS_PORT + 100 + 10 * index + attempt
                simulator = stand_in(port, tcp, overrides)
                try:
                    time.sleep(1.0)
                    out = Path(folder) / f"mobilesim-{index}-{attempt}"
                    report, wall = launch(DEPLOYMENTS / "thesis_h1_mobilesim.yaml",
                                          [*settings, f"pioneer.address=tcp/127.0.0.1:{tcp}"],
                                          out, port + 1, timeout=1800)
                finally:
                    os.killpg(simulator.pid, signal.SIGTERM)
                    simulator.wait(30)
                lines.append(row(label, report, wall))
                print(lines[-1], flush=True)
    finish_table(lines, args.markdown)


if __name__ == "__main__":
    main()
