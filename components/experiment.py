"""Experiment: the protocol. Explore, fit, then control to the origin from each start pose.

Only this component and the simulator read the true pose: it is what the report measures.
"""

from __future__ import annotations

import threading
from functools import partial
from typing import Any

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource, Receptacle
from zccm.interfaces.thesis import (
    Control,
    Exploration,
    ExplorationDataset,
    FitReport,
    GoalDistance,
    Pose2D,
    RunResult,
    SensorObservation,
    Simulator,
    VelocityCommand,
)
from zccm.interfaces.vision import Image

from .images import decode
from .report import (
    plot_camera_view,
    plot_sensor_space,
    plot_timeline,
    plot_trajectories,
    write_report,
)


def goal_line_crossing(before: tuple[float, float, float],
                       after: tuple[float, float, float]) -> tuple[float, float, float] | None:
    """The pose where x passed 0 between two poses, by linear interpolation; None if not."""
    if not before[0] < 0.0 <= after[0]:
        return None
    w = -before[0] / (after[0] - before[0])
    return (0.0, before[1] + w * (after[1] - before[1]), before[2] + w * (after[2] - before[2]))


class Experiment(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        starts: list[tuple[float, float, float]] = Field([(-2.0, 0.5, 0.785398)], min_length=1)
        run_timeout: float = Field(30.0, gt=0)  # s of sim time per run
        success_distance: float = Field(0.05, gt=0)  # m from the exploration origin
        explore_timeout: float = Field(3000.0, gt=0)  # s of sim time
        explore: bool = True  # false: use the map the mapper loaded (mapper.load)
        # end each run where the true pose reaches x = 0, the PPO task's end with u1 fixed
        # (sim/steering_env.py): the run's final pose is the crossing, interpolated
        goal_line: bool = False

    observation = EventSink(SensorObservation)
    dataset = EventSink(ExplorationDataset)
    fit = EventSink(FitReport)
    result = EventSink(RunResult)
    pose = EventSink(Pose2D)
    image = EventSink(Image, latest_only=True)  # camera plans: for the camera-view figure
    command = EventSink(VelocityCommand)  # the controller's, for the timeline figure
    distance = EventSource(GoalDistance)
    simulator = Receptacle(Simulator, timeout=5.0)
    exploration = Receptacle(Exploration, timeout=5.0, optional=True)  # not with explore: false
    control = Receptacle(Control, timeout=5.0)
    finite = True

    def configure(self) -> None:
        self.sensor_label = ""
        self.data: ExplorationDataset | None = None
        self.fitted: FitReport | None = None
        self.results: dict[int, RunResult] = {}
        self.awaited: int | None = None  # the run under way
        self.trail: list[tuple[float, float, float]] = []
        self.times: list[float] = []  # the stamp of each pose of the trail
        self.commands: list[tuple[float, float, float]] = []  # (stamp, u1, u2) in the run
        self.recording = False
        self.lock = threading.Lock()
        self.frame: Image | None = None
        self.crossing: tuple[float, float, float] | None = None

    def on_observation(self, observation: SensorObservation) -> None:
        self.sensor_label = observation.source

    def on_dataset(self, data: ExplorationDataset) -> None:
        self.data = data

    def on_fit(self, report: FitReport) -> None:
        self.fitted = report

    def on_result(self, result: RunResult) -> None:
        """Only the result of the run under way counts (the rule of components/answers.py):
        a stray or repeated one is dropped and counted, never a run ended by it."""
        if result.run != self.awaited or result.run in self.results:
            self.reject(self.result, f"RunResult for run {result.run} answers no run of "
                        f"{self.name} (awaiting: {self.awaited})")
            return
        self.results[result.run] = result

    def on_image(self, image: Image) -> None:
        self.frame = image

    def on_command(self, command: VelocityCommand) -> None:
        if self.recording:
            with self.lock:
                self.commands.append((command.stamp, command.u1, command.u2))

    def on_pose(self, pose: Pose2D) -> None:
        if self.recording:
            with self.lock:
                if self.attributes.goal_line and self.crossing is None and self.trail:
                    self.crossing = goal_line_crossing(self.trail[-1], (pose.x, pose.y,
                                                                        pose.theta))
                self.trail.append((pose.x, pose.y, pose.theta))
                self.times.append(pose.stamp)
            self.distance.push(GoalDistance(stamp=pose.stamp, run=self.awaited or 0,
                                            distance=float(np.hypot(pose.x, pose.y))))

    def run(self) -> None:
        a = self.attributes
        # the sensor's first word names it in the report; a plan without one (a controller
        # on the pose) goes on after a simulated second
        self.wait_for(lambda: bool(self.sensor_label), timeout=1.0)
        if a.explore:
            self.exploration.start()
            if not self.wait_for(lambda: self.fitted is not None and self.data is not None,
                                 timeout=a.explore_timeout):
                raise TimeoutError("exploration and fit did not finish in time")
        runs: list[dict[str, Any]] = []
        paths: list[np.ndarray] = []
        timelines: list[dict[str, np.ndarray]] = []
        for index, start in enumerate(a.starts):
            self.progress(index, len(a.starts), text=f"control run {index + 1}")
            self.simulator.teleport(*start)
            with self.lock:
                self.trail, self.times, self.commands, self.crossing = [], [], [], None
            self.sleep(0.05)  # a fresh observation from the new pose
            self.recording = True
            self.awaited = index
            self.control.start(index, a.run_timeout)
            arrived = self.wait_for(partial(self._run_over, index), timeout=a.run_timeout + 5.0)
            if self.crossing is not None and index not in self.results:
                self.control.end(index)
                arrived = self.wait_for(lambda i=index: i in self.results, timeout=5.0)
            self.recording = False
            truth = self.simulator.truth()
            final = list(self.crossing) if self.crossing else [truth.x, truth.y, truth.theta]
            distance = float(np.hypot(final[0], final[1]))
            result = self.results.get(index)
            converged = bool(arrived and result is not None and result.converged)
            runs.append({"start": list(start), "final_pose": final, "final_distance": distance,
                         "converged": converged,
                         "sim_time_s": result.sim_time_s if result else a.run_timeout,
                         "reason": result.reason if result else "no result",
                         "observation_age_s": result.observation_age_s if result else None,
                         "final_chained": result.final_chained if result else None})
            with self.lock:
                paths.append(np.array(self.trail).reshape(-1, 3))
                timelines.append({"pose_time": np.array(self.times),
                                  "commands": np.array(self.commands).reshape(-1, 3)})
        self.progress(len(a.starts), len(a.starts), text="report")
        report = self._report(runs)
        self._figures(runs, paths, timelines)
        fit = report["fit"]
        self.finish({"success": report["success"],
                     "fit_max_error": fit["max_error"] if fit else None,
                     "final_distances": [round(r["final_distance"], 4) for r in runs]})

    def _run_over(self, index: int) -> bool:
        return index in self.results or self.crossing is not None

    def _report(self, runs: list[dict]) -> dict:
        stages = self.data.stages if self.data else []
        fitted = self.fitted
        report = {
            "deployment": self.context.deployment,
            "sensor_map": self.sensor_label,
            "observations": {"stage1": stages.count(1), "stage2": stages.count(2),
                             "total": len(stages)},
            "fit": None if fitted is None else {
                "max_error": fitted.max_error, "rms_error": fitted.rms_error,
                "max_error_axes": fitted.max_error_axes, "observations": fitted.observations,
                "kernels": fitted.kernels, "sigma": fitted.sigma},
            "virtual_input": None if self.data is None else {
                "rotation_s": self.data.virtual_rotation,
                "drive_per_unit_s": self.data.drive_per_unit},
            "runs": runs,
            "success": all(r["converged"] and r["final_distance"] <
                           self.attributes.success_distance for r in runs),
        }
        write_report(self.out_dir / "report.json", report)
        return report

    def _figures(self, runs: list[dict], paths: list[np.ndarray],
                 timelines: list[dict[str, np.ndarray]]) -> None:
        plot_trajectories(self.out_dir / "trajectory.png", runs, paths)
        plot_timeline(self.out_dir / "timeline.png", runs, paths, timelines)
        if self.data is not None and self.fitted is not None:
            plot_sensor_space(self.out_dir / "sensor_space.png",
                              np.array(self.data.observations), self.data.stages,
                              np.array(self.fitted.kernel_centres),
                              np.array(self.fitted.time_axis), self.sensor_label)
            frame = decode(self.frame)[0] if self.frame is not None else None
            if frame is not None:
                plot_camera_view(self.out_dir / "camera_view.png", frame,
                                 np.array(self.data.observations), self.data.stages,
                                 np.array(self.fitted.time_axis))
