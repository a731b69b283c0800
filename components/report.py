"""The experiment's report and figures, as plain functions of what was collected."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from zccm.sim.sensors import SensorMapError, SensorModel

if TYPE_CHECKING:
    from types import ModuleType


def pyplot() -> ModuleType:
    """matplotlib on its file backend, imported at the first figure: the launcher imports
    this module with the plan's components to check the plan, and pyplot costs it a second
    of CPU at every launch."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_report(path: Path, report: dict[str, Any]) -> None:
    path.write_text(json.dumps(report, indent=2))


def metres(distance: float) -> str:
    """A distance short enough to read and precise enough to tell runs apart."""
    return f"{distance:.3f} m" if distance >= 0.01 else f"{distance * 1000:.2f} mm"


def plot_trajectories(path: Path, runs: list[dict[str, Any]],
                      paths: list[np.ndarray]) -> None:
    """Each run in its own colour, labelled by its start and final distance; the axes fit
    the paths (equal scale), and the figure takes their shape, so no part of it is empty."""
    plt = pyplot()
    points = np.vstack([np.zeros((1, 2))] + [np.array(r["start"][:2])[None] for r in runs]
                       + [np.array(r["final_pose"][:2])[None] for r in runs]
                       + [trail[:, :2] for trail in paths if len(trail)])
    low, high = points.min(axis=0), points.max(axis=0)
    margin = max(0.15 * float((high - low).max()), 0.3)
    low, high = low - margin, high + margin
    width, height = high - low
    scale = 6.0 / max(width, height)
    figure, axes = plt.subplots(figsize=(max(width * scale, 4.5),
                                         max(height * scale, 3.0) + 0.3 * len(runs) + 0.8))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for index, (run, trail) in enumerate(zip(runs, paths, strict=True)):
        colour = colours[index % len(colours)]
        x, y, theta = run["start"]
        label = (f"run {index + 1}: from ({x:.2f} m, {y:.2f} m, {np.degrees(theta):.0f}°), "
                 f"final distance {metres(run['final_distance'])}")
        if len(trail):
            axes.plot(trail[:, 0], trail[:, 1], lw=1.5, color=colour, label=label)
        else:
            axes.plot([], [], color=colour, label=label + " (no path)")
        axes.plot(x, y, "o", color=colour)
        axes.arrow(x, y, 0.2 * np.cos(theta), 0.2 * np.sin(theta), width=0.01, color=colour)
        fx, fy, _ = run["final_pose"]
        axes.plot(fx, fy, "x", color=colour, markersize=8)
    axes.plot(0, 0, "k+", markersize=14, label="goal: the exploration origin")
    axes.set_xlim(low[0], high[0])
    axes.set_ylim(low[1], high[1])
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    axes.set_title("Trajectories in the plane (true pose; o start, x end)")
    axes.set_aspect("equal")
    axes.grid(True, alpha=0.3)
    axes.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, frameon=False)
    figure.tight_layout()
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)


def plot_timeline(path: Path, runs: list[dict[str, Any]], paths: list[np.ndarray],
                  timelines: list[dict[str, np.ndarray]]) -> None:
    """Distance to the goal and the commands u1, u2 against time, one row per quantity and
    one line per run, time counted from each run's start."""
    plt = pyplot()
    figure, (distance, forward, turn) = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for index, (run, trail, timeline) in enumerate(zip(runs, paths, timelines, strict=True)):
        colour = colours[index % len(colours)]
        times, commands = timeline["pose_time"], timeline["commands"]
        origin = min([*times[:1], *commands[:1, 0]], default=0.0)
        distance.plot(times - origin, np.hypot(trail[:, 0], trail[:, 1]), color=colour,
                      label=f"run {index + 1} (final {metres(run['final_distance'])})")
        forward.step(commands[:, 0] - origin, commands[:, 1], where="post", color=colour)
        turn.step(commands[:, 0] - origin, commands[:, 2], where="post", color=colour)
    distance.set_ylabel("distance to goal (m)")
    forward.set_ylabel("u1, forward (m/s)")
    turn.set_ylabel("u2, rotation (rad/s)")
    turn.set_xlabel("time since the run's start (s, simulated)")
    distance.set_title("Control runs: distance to the goal and the controller's commands")
    for axes in (distance, forward, turn):
        axes.grid(True, alpha=0.3)
    distance.legend(loc="upper right", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def sensor_axis_labels(label: str) -> list[str]:
    """What each sensor coordinate is and its unit: the camera's pixels and heading, a map's
    expressions (in x, y in m and theta in rad), a coordinate equal to one of them in its
    unit, any other a number without unit."""
    if label == "camera":
        return ["s1 = u, image column (px)", "s2 = v, image row (px)",
                "s3 = beacon heading in the image (rad)"]
    units = {"x": "m", "y": "m", "theta": "rad"}
    try:
        expressions = SensorModel(label).expressions
    except SensorMapError:
        return ["s1", "s2", "s3"]
    return [f"s{i + 1} = {text}" + (f" ({units[text]})" if text in units else " (no unit)")
            for i, text in enumerate(expressions)]


def plot_sensor_space(path: Path, observations: np.ndarray, stages: list[int],
                      kernels: np.ndarray, axis: np.ndarray, label: str) -> None:
    plt = pyplot()
    figure = plt.figure(figsize=(7, 6))
    axes = figure.add_subplot(projection="3d")
    stage = np.array(stages)
    axes.scatter(*kernels.T, s=6, c="lightgray", alpha=0.5, label="kernel centres")
    axes.scatter(*observations[stage == 1].T, s=10, c="tab:orange", label="stage 1 observations")
    axes.scatter(*observations[stage == 2].T, s=12, c="tab:blue", label="stage 2 observations")
    axes.plot(*axis.T, c="tab:red", lw=2, label="time axis (phi = (tau, 0, 0))")
    first, second, third = sensor_axis_labels(label)
    axes.set_xlabel(first, fontsize=8)
    axes.set_ylabel(second, fontsize=8)
    axes.set_zlabel(third, fontsize=8)
    axes.set_title(f"Sensor space ({label})")
    axes.legend(loc="upper left", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_camera_view(path: Path, frame: np.ndarray, observations: np.ndarray,
                     stages: list[int], axis: np.ndarray) -> None:
    """The camera's last frame with the explored detections and the learned time axis."""
    plt = pyplot()
    height, width = frame.shape[:2]
    figure, axes = plt.subplots(figsize=(10, 10 * height / width + 0.6))
    axes.imshow(frame[:, :, ::-1])
    stage = np.array(stages)
    for number, colour in ((1, "tab:orange"), (2, "tab:cyan")):
        chosen = observations[stage == number]
        if len(chosen):
            axes.scatter(chosen[:, 0], chosen[:, 1], s=8, c=colour,
                         label=f"stage {number} detections")
    if len(axis):
        axes.plot(axis[:, 0], axis[:, 1], c="tab:red", lw=2, label="time axis, phi = (tau, 0, 0)")
    axes.set_xlim(0, width)
    axes.set_ylim(height, 0)
    axes.set_title("Camera view: detections while exploring, and the learned time axis")
    axes.legend(loc="lower right", fontsize=8)
    axes.set_axis_off()
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
