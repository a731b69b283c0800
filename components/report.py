"""The experiment's report and figures, as plain functions of what was collected."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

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


def plot_trajectories(path: Path, runs: list[dict[str, Any]],
                      paths: list[np.ndarray]) -> None:
    plt = pyplot()
    figure, axes = plt.subplots(figsize=(6, 6))
    for run, trail in zip(runs, paths, strict=True):
        if len(trail):
            axes.plot(trail[:, 0], trail[:, 1], lw=1.5)
        x, y, theta = run["start"]
        axes.plot(x, y, "o", color="tab:green")
        axes.arrow(x, y, 0.25 * np.cos(theta), 0.25 * np.sin(theta), width=0.01,
                   color="tab:green")
        fx, fy, _ = run["final_pose"]
        axes.plot(fx, fy, "x", color="tab:red")
    axes.plot(0, 0, "k+", markersize=14, label="exploration origin")
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    axes.set_title("Trajectories in the plane (true pose)")
    axes.set_aspect("equal")
    axes.grid(True, alpha=0.3)
    axes.legend(loc="best")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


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
    axes.set_xlabel("s1")
    axes.set_ylabel("s2")
    axes.set_zlabel("s3")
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
