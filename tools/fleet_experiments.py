"""Seed 004's fleet cases through the framework, and the fleet at scale: each a real `zccm
launch` of a deployments/fleet_*.yaml plan, one node per robot, read back from its
fleet_report.json.

    python tools/fleet_experiments.py [--quick] [--json F] [--figures DIR] [--router]

Prints, and writes as JSON: the navigation cases (figs. 5, 6), the potential-field
formations (figs. 9, 10), the virtual structure with the connected and the disconnected
graph (figs. 11, 12), the formation error against the neighbours' link sampled and
quantized (the seed's communication constraints), and fleet_scale.yaml at N = 5, 10, 20:
launch time, simulated seconds per wall second, formation error and CPU per robot.
``--quick``: one sampling and one quantization case, and N = 5 only. ``--router``: only
the scale rows, every node a client of one `zccm router` on this machine (``mode: client``),
against the peers of the default.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
PLANS = ROOT / "deployments"
PORT = 19430


def run(plan: str, *, sets: tuple[str, ...] = (), variables: tuple[str, ...] = (),
        figure: Path | None = None, domain: Path | None = None) -> dict[str, Any]:
    """One launch: its fleet report, wall time, launch time and the CPU it took."""
    out = Path(tempfile.mkdtemp(prefix="fleet-"))
    command = [sys.executable, "-m", "zccm", "launch", str(PLANS / plan), "--out", str(out)]
    if domain is not None:
        command += ["--domain", str(domain)]
    for item in sets:
        command += ["--set", item]
    for item in variables:
        command += ["--var", item]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    result = subprocess.run(command, env=dict(os.environ, ZCCM_PORT=str(PORT)),
                            capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    report_file = out / "fleet_report.json"
    if result.returncode != 0 or not report_file.exists():
        raise RuntimeError(f"{plan} {sets} {variables}: exit {result.returncode}\n"
                           f"{result.stderr[-3000:]}")
    report = json.loads(report_file.read_text())
    active = re.search(r"instances active on .* in ([0-9.]+) s", result.stderr)
    clock = re.search(r"ticks to ([0-9.]+) s of sim time in ([0-9.]+) s", result.stderr)
    report["wall_s"] = round(wall, 2)
    report["launch_s"] = float(active.group(1)) if active else None
    if clock:
        report["sim_per_wall"] = round(float(clock.group(1)) / float(clock.group(2)), 2)
    report["cpu_s"] = round(after.ru_utime + after.ru_stime - before.ru_utime
                            - before.ru_stime, 1)
    if figure is not None:
        shutil.copy(out / "fleet.png", figure)
    shutil.rmtree(out, ignore_errors=True)
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--figures", type=Path, help="write each case's fleet.png here")
    parser.add_argument("--router", action="store_true",
                        help="only the scale rows, every node a client of one router")
    args = parser.parse_args()
    figures = args.figures
    if figures:
        figures.mkdir(parents=True, exist_ok=True)

    def picture(name: str) -> Path | None:
        return figures / f"{name}.png" if figures else None

    results: dict[str, Any] = {}
    if args.router:
        through_router(args, results)
        return
    print("case | final distance to goal (m) | least clearance (m) | wall (s)")
    for name, sets in (("track: obstacles (fig. 6)", ()),
                       ("track: sinusoid (fig. 5)", ("controller.path=sinusoid",
                                                      "world.boxes=[]",
                                                      "monitor.goal=[10, -1.088]"))):
        report = run("fleet_track.yaml", sets=sets, figure=picture(name.split()[1]))
        results[name] = report
        print(f"{name} | {report['goal_distance_m']['robot']} | {report['clearance_m']} |"
              f" {report['wall_s']}")
    for name, plan in (("platoon (fig. 9)", "fleet_platoon.yaml"),
                       ("triangle (fig. 10)", "fleet_triangle.yaml")):
        report = run(plan, figure=picture(plan.removesuffix(".yaml")))
        results[name] = report
        print(f"{name} | {report['final_poses']} | {report['clearance_m']} | {report['wall_s']}")
    print("\nvirtual structure | formation error max after push | mean after push | final"
          " (m) | wall (s)")
    for graph in ("connected", "disconnected"):
        report = run("fleet_virtual.yaml", variables=(f"graph={graph}",),
                     figure=picture(f"virtual_{graph}"))
        results[f"virtual: {graph}"] = report
        error = report["formation_error_m"]
        print(f"{graph} | {error['max_after_push']} | {error['mean_after_push']} |"
              f" {error['final']} | {report['wall_s']}")
    print("\nneighbours' link (connected graph) | formation error mean after push (m) |"
          " max after push | final")
    periods = (0.1, 0.5) if args.quick else (0.05, 0.1, 0.2, 0.5, 1.0)
    steps = (0.05,) if args.quick else (0.005, 0.01, 0.02, 0.05, 0.1)
    for variable, values in (("period", periods), ("step", steps)):
        for value in values:
            report = run("fleet_virtual.yaml", variables=(f"{variable}={value}",))
            results[f"virtual: {variable} {value}"] = report
            error = report["formation_error_m"]
            what = "sampled every" if variable == "period" else "quantized to"
            print(f"{what} {value} | {error['mean_after_push']} | {error['max_after_push']} |"
                  f" {error['final']}")
    scale(args, results, picture)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


def scale(args: argparse.Namespace, results: dict[str, Any], picture: Any,
          domain: Path | None = None) -> None:
    print("\nfleet_scale | launch (s) | sim s per wall s | formation error mean after push"
          " (m) | CPU per robot per sim s (s)")
    for robots in (5,) if args.quick else (5, 10, 20):
        report = run("fleet_scale.yaml", variables=(f"robots={robots}",), domain=domain,
                     figure=picture(f"scale_{robots}") if domain is None else None)
        results[f"scale{' via router' if domain else ''}: {robots}"] = report
        error = report["formation_error_m"]
        per_robot = round(report["cpu_s"] / robots / 30.0, 3)
        report["cpu_per_robot_per_sim_s"] = per_robot
        print(f"N = {robots} | {report['launch_s']} | {report.get('sim_per_wall')} |"
              f" {error['mean_after_push']} | {per_robot}")


def through_router(args: argparse.Namespace, results: dict[str, Any]) -> None:
    """The scale rows with every node a client of one router on this machine."""
    folder = Path(tempfile.mkdtemp(prefix="fleet-router-"))
    domain = folder / "clients.yaml"
    endpoint = f"tcp/127.0.0.1:{PORT + 40}"
    domain.write_text(f"mode: client\nrouter: [{endpoint}]\n")
    router = subprocess.Popen([sys.executable, "-m", "zccm", "router", "--domain", str(domain),
                               "--listen", endpoint], env=dict(os.environ, ZCCM_PORT=str(PORT)),
                              stderr=subprocess.PIPE, text=True)
    try:
        assert router.stderr is not None
        if "router ready" not in router.stderr.readline():
            raise RuntimeError("the router did not start")
        scale(args, results, None, domain)
    finally:
        router.terminate()
        router.wait(30)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
