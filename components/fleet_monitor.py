"""FleetMonitor: a fleet run's protocol and measure. It reads every robot's true pose and
the formation errors the robots report, pushes one robot out of place when asked (seed
004's robot 3 at t = 5 s), ends the run after ``duration`` of simulated time, and writes
fleet_report.json and fleet.png."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from zccm import Component, EventSink, Receptacle
from zccm.interfaces.fleet import FormationError, Scene
from zccm.interfaces.thesis import Pose2D, Simulator

from .fleet_report import clearance, plot_fleet
from .report import write_report


class Push(BaseModel):
    model_config = ConfigDict(extra="forbid")
    robot: str  # the simulator instance to push (its facet is the monitor's ``disturb``)
    at: float = Field(5.0, ge=0)  # s of simulated time
    dx: float = 0.0
    dy: float = -0.2


SILENT = 0.5  # s of simulated time after its last error a robot is counted as lost


class FleetMonitor(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        duration: float = Field(30.0, gt=0)  # s of simulated time
        push: Push | None = None
        snapshots: list[float] = [0.0, 4.0, 5.0, 30.0]  # s: formation shapes drawn
        goal: tuple[float, float] | None = None  # where a navigating robot should end
        title: str = "fleet"

    pose = EventSink(Pose2D)  # every robot's true pose
    error = EventSink(FormationError)  # a virtual structure's robots, if any
    scene = EventSink(Scene, latest_only=True)  # for the obstacles
    disturb = Receptacle(Simulator, timeout=5.0, optional=True)
    finite = True

    def configure(self) -> None:
        self.paths: dict[str, list[tuple[float, float, float, float]]] = {}
        self.errors: dict[int, list[tuple[float, float]]] = {}  # index -> (t, |e|)
        self.boxes: list[tuple[float, float, float]] = []
        self.radius = 0.0

    def on_pose(self, pose: Pose2D) -> None:
        self.paths.setdefault(pose.robot or "robot", []).append(
            (pose.stamp, pose.x, pose.y, pose.theta))

    def on_error(self, message: FormationError) -> None:
        self.errors.setdefault(message.index, []).append(
            (message.stamp, float(np.hypot(*message.error[:2]))))

    def on_scene(self, scene: Scene) -> None:
        self.boxes, self.radius = scene.boxes, scene.robot_radius

    def run(self) -> None:
        a = self.attributes
        started = self.now()
        if a.push is not None:
            self.sleep(max(0.0, started + a.push.at - self.now()))
            with self.exclusive():
                last = self.paths.get(a.push.robot, [])[-1:]
            if last:
                _, x, y, theta = last[0]
                self.disturb.teleport(x + a.push.dx, y + a.push.dy, theta)
                self.log.info("pushed %s by (%.2f, %.2f) m at t = %.2f s", a.push.robot,
                              a.push.dx, a.push.dy, self.now())
        self.sleep(max(0.0, started + a.duration - self.now()))
        with self.exclusive():
            paths = {name: np.array(rows) for name, rows in self.paths.items()}
            errors = {i: np.array(rows) for i, rows in self.errors.items()}
        self.finish(self._report(paths, errors))

    def _report(self, paths: dict[str, np.ndarray], errors: dict[int, np.ndarray]
                ) -> dict[str, Any]:
        a = self.attributes
        final = {name: path[-1, 1:].round(4).tolist() for name, path in paths.items()}
        report: dict[str, Any] = {"title": a.title, "final_poses": final,
                                  "last_heard_s": {name: round(float(path[-1, 0]), 3)
                                                   for name, path in paths.items()},
                                  "clearance_m": clearance(paths, self.boxes, self.radius)}
        if a.goal is not None:
            report["goal_distance_m"] = {name: round(float(np.hypot(*(p[-1, 1:3]
                                                                         - a.goal))), 4)
                                         for name, p in paths.items()}
        if errors:
            times = sorted({round(t, 6) for rows in errors.values() for t in rows[:, 0]})
            # over the robots still heard from: one lost for good leaves the mean
            mean = [float(np.mean([np.interp(t, rows[:, 0], rows[:, 1])
                                   for rows in errors.values()
                                   if t <= rows[-1, 0] + SILENT])) for t in times]
            after = [m for t, m in zip(times, mean, strict=True)
                     if a.push is None or t >= times[0] + a.push.at]
            report["formation_error_m"] = {"final": round(mean[-1], 5),
                                           "max_after_push": round(max(after), 5),
                                           "mean_after_push": round(float(np.mean(after)), 5)}
            error_series = (np.array(times), np.array(mean))
        else:
            error_series = None
        write_report(self.out_dir / "fleet_report.json", report)
        plot_fleet(self.out_dir / "fleet.png", paths, self.boxes, a.snapshots, error_series,
                   a.title)
        return report
