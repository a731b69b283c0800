"""Experiment speed: the method in one process against the same experiment through `zccm launch`.

    python tools/bench/experiment_speed.py [--cases h1,h2,camera] [--set K=V ...] [--json]

For each case, in one invocation: the method driven in this process without Zenoh (the same
algorithms, the sim/ robot stepped every 10 ms and its sensor; for the camera, every frame
rendered, JPEG-encoded, decoded and searched at 15 fps as the plan's camera and detector do),
then the plan launched with ``clock.rate=max``. It prints both wall times, their ratio, and
both results (observations, fit error, final distance), which agree when both succeed.
``--set`` passes overrides to every launch (``--set clock.lead=0``: the exact lockstep).

Two in-process baselines are timed: ``direct`` reads the sensor only when the method asks
(tests/thesis/test_method.py's probe), ``stepped`` evaluates it at every step as the SensorMap
component does; the ratio is taken against ``stepped``, the same work the plan does.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from zccm.algorithms.beacon import BeaconFinder
from zccm.algorithms.exploration import ExplorationConfig, ExplorationMethod
from zccm.algorithms.rbf import fit, fit_errors
from zccm.algorithms.time_axis import TimeAxisLaw, drive_to_origin
from zccm.components.images import decode, encode
from zccm.sim.camera import PinholeCamera
from zccm.sim.kinematics import DriveModel, Robot
from zccm.sim.render import Renderer
from zccm.sim.sensors import SensorModel

ROOT = Path(__file__).resolve().parents[2]
START = np.array([-2.0, 0.5, np.pi / 4])
STEP = 0.01
CLOCK = re.compile(r"clock: (\d+) ticks to ([0-9.]+) s of sim time in ([0-9.]+) s: per tick"
                   r" (\d+) µs waiting for followers, (\d+) µs putting it")


class SteppedProbe:
    """The robot stepped at the plan's 10 ms; ``every_step``: the sensor read at each step,
    as the SensorMap component publishes it, else only when the method asks."""

    def __init__(self, robot: Robot, sensors: Callable[[np.ndarray], np.ndarray],
                 every_step: bool) -> None:
        self.robot, self.sensors, self.every_step = robot, sensors, every_step
        self.steps = 0
        self.latest = sensors(robot.pose)

    def move(self, u1: float, u2: float, duration: float) -> None:
        steps = max(1, int(np.ceil(duration / STEP)))
        for _ in range(steps):
            self.robot.step(u1, u2, duration / steps)
            self.tick()

    def tick(self) -> None:
        self.steps += 1
        if self.every_step:
            self.latest = self.sensors(self.robot.pose)

    def observe(self) -> np.ndarray:
        return self.latest if self.every_step else self.sensors(self.robot.pose)

    def teleport(self, pose: np.ndarray) -> None:
        self.robot.teleport(pose)
        self.latest = self.sensors(pose)  # the sensor's next publication, from there


class CameraSensor:
    """What the camera plan's SimCamera and BeaconDetector do with a pose: render, encode,
    decode, search; the observation of the last frame with a detection."""

    def __init__(self, width: int, height: int) -> None:
        self.renderer = Renderer(PinholeCamera(width, height), noise=2.0, lighting=0.03)
        self.finder = BeaconFinder()
        self.frames = self.detections = 0
        self.last = np.zeros(3)

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        frame, _ = decode(encode(self.renderer.render(pose), 0.0))
        self.frames += 1
        found = self.finder.detect(frame) if frame is not None else None
        if found is not None:
            self.detections += 1
            self.last = found.observation
        return self.last


class FrameProbe(SteppedProbe):
    """The camera's frames at ``fps`` of simulated time, whatever the method asks."""

    def __init__(self, robot: Robot, camera: CameraSensor, fps: float) -> None:
        self.period, self.since = 1.0 / fps, 0.0
        super().__init__(robot, camera, every_step=True)

    def tick(self) -> None:
        self.steps += 1
        self.since += STEP
        if self.since >= self.period - 1e-9:
            self.since -= self.period
            self.latest = self.sensors(self.robot.pose)

    def observe(self) -> np.ndarray:
        self.move(0.0, 0.0, self.period)  # a frame taken at rest
        return self.latest


@dataclass
class Case:
    plan: str
    sets: list[str]
    probe: Callable[[bool], SteppedProbe]
    config: dict[str, Any] = field(default_factory=dict)
    success_distance: float = 0.05


def sensor_probe(spec: str) -> Callable[[bool], SteppedProbe]:
    return lambda every_step: SteppedProbe(Robot(DriveModel()), SensorModel(spec), every_step)


def camera_probe(every_step: bool) -> SteppedProbe:
    robot = Robot(DriveModel(max_speed=1.2, max_turn_rate=5.236))
    camera = CameraSensor(960, 540)
    if not every_step:
        return SteppedProbe(robot, camera, every_step=False)
    return FrameProbe(robot, camera, fps=15.0)


CASES = {
    "h1": Case("deployments/thesis_h1.yaml", [], sensor_probe("H1")),
    "h2": Case("deployments/thesis_h2.yaml", [], sensor_probe("H2")),
    "camera": Case("deployments/thesis_camera.yaml",
                   ["camera.width=960", "camera.height=540",
                    "experiment.starts=[[-2.0, 0.5, 0.785398]]"],
                   camera_probe, {"decouple": False}),
}


def in_process(case: Case, every_step: bool) -> dict[str, Any]:
    """Stage 1, Stage 2, the fit and the control from the thesis's start, timed whole."""
    started = time.perf_counter()
    probe = case.probe(every_step)
    virtual, data = ExplorationMethod(probe, ExplorationConfig(**case.config)).run()
    s, z = data.arrays(for_fit=True)
    model = fit(s, z)
    probe.teleport(START.copy())
    converged = drive_to_origin(probe, model, TimeAxisLaw(), virtual.mixing, moves=2000)
    distance = float(np.hypot(*probe.robot.pose[:2]))
    return {"wall_s": time.perf_counter() - started, "steps": probe.steps,
            "observations": len(data.stage), "fit_max_error": fit_errors(model, s, z)[0],
            "final_distance": distance,
            "success": converged and distance < case.success_distance}


def launched(case: Case, port: int, overrides: list[str]) -> dict[str, Any]:
    """The plan through ``zccm launch`` at ``clock.rate=max``, timed from the command's start
    to its end (containers' start-up and shut-down included) and from the clock's own log."""
    sets = [arg for s in ["clock.rate=max", *case.sets, *overrides] for arg in ("--set", s)]
    env = dict(os.environ, ZCCM_PORT=str(port))
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        result = subprocess.run([sys.executable, "-m", "zccm", "launch", case.plan, *sets,
                                 "--out", out], cwd=ROOT, env=env, capture_output=True,
                                text=True, timeout=1800)
        wall = time.perf_counter() - started
        if result.returncode != 0:
            raise RuntimeError(f"{case.plan} failed:\n{result.stderr[-3000:]}")
        report = json.loads((Path(out) / "report.json").read_text())
    [run] = report["runs"]
    clock = CLOCK.search(result.stderr)
    ticks = {} if clock is None else {
        "ticks": int(clock.group(1)), "sim_s": float(clock.group(2)),
        "ticking_s": float(clock.group(3)), "waiting_us_per_tick": int(clock.group(4)),
        "stepping_us_per_tick": int(clock.group(5))}
    return {"wall_s": wall, "observations": report["observations"]["total"],
            "fit_max_error": report["fit"]["max_error"] if report["fit"] else None,
            "final_distance": run["final_distance"], "success": report["success"], **ticks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", default="h1,h2,camera",
                        help=f"comma-separated, of {', '.join(CASES)}")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="an override for every launch, as zccm launch --set")
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    args = parser.parse_args()
    names = [name.strip() for name in args.cases.split(",")]
    unknown = [name for name in names if name not in CASES]
    if unknown:
        parser.error(f"unknown case {', '.join(unknown)}: choose from {', '.join(CASES)}")
    results: dict[str, Any] = {}
    for index, name in enumerate(names):
        case = CASES[name]
        direct = in_process(case, every_step=False)
        stepped = in_process(case, every_step=True)
        plan = launched(case, 17700 + index, args.set)
        results[name] = {"direct": direct, "stepped": stepped, "launch": plan,
                         "ratio": plan["wall_s"] / stepped["wall_s"],
                         "agree": stepped["success"] and plan["success"]}
        if not args.json:
            print(_line(name, results[name]), flush=True)
    if args.json:
        print(json.dumps({"machine": _machine(), "overrides": args.set, "cases": results},
                         indent=2))


def _line(name: str, r: dict[str, Any]) -> str:
    d, s, p = r["direct"], r["stepped"], r["launch"]
    clock = (f"; {p['ticks']} ticks, per tick {p['waiting_us_per_tick']} µs waiting,"
             f" {p['stepping_us_per_tick']} µs stepping" if "ticks" in p else "")
    return (f"{name}: launch {p['wall_s']:.1f} s, in process {s['wall_s']:.2f} s stepped"
            f" ({d['wall_s']:.2f} s direct): ratio {r['ratio']:.1f}x{clock}\n"
            f"  in process: {s['observations']} observations, max fit error"
            f" {s['fit_max_error']:.2g}, final distance {s['final_distance'] * 1000:.1f} mm\n"
            f"  launch:     {p['observations']} observations, max fit error"
            f" {p['fit_max_error']:.2g}, final distance {p['final_distance'] * 1000:.1f} mm;"
            f" {'agree' if r['agree'] else 'DO NOT AGREE'}")


def _machine() -> dict[str, Any]:
    return {"cpus": os.cpu_count(), "python": sys.version.split()[0],
            "load": os.getloadavg()[0]}


if __name__ == "__main__":
    main()
