"""The experiment's figures read at a glance: each run named by its start and final distance,
axes that fit the paths, coordinates with their units."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.image import imread

from zccm.components.report import metres, plot_timeline, plot_trajectories, sensor_axis_labels


def _run(start: tuple[float, float, float], distance: float) -> dict:
    return {"start": list(start), "final_pose": [distance, 0.0, 0.0], "final_distance": distance}


def _path(start: tuple[float, float, float]) -> np.ndarray:
    steps = np.linspace(1.0, 0.0, 50)[:, None]
    return np.hstack([np.array(start[:2])[None] * steps, np.zeros((50, 1))])


def _used_share(image: np.ndarray, axis: int) -> float:
    """The share of rows (axis 1) or columns (axis 0) with anything drawn."""
    drawn = (image[:, :, :3] < 0.95).any(axis=2)
    return float(drawn.any(axis=axis).mean())


def test_the_trajectories_take_the_paths_shape_and_name_every_run(tmp_path: Path) -> None:
    starts = [(-0.2, 2.0, 1.0), (0.2, -2.0, -1.0)]  # a tall, narrow area
    runs = [_run(starts[0], 0.0004), _run(starts[1], 0.031)]
    plot_trajectories(tmp_path / "t.png", runs, [_path(s) for s in starts])
    image = imread(tmp_path / "t.png")
    assert image.shape[0] > image.shape[1]  # taller than wide, as the paths are
    assert _used_share(image, 0) > 0.8 and _used_share(image, 1) > 0.8


def test_distances_are_written_precisely_enough_to_tell_runs_apart() -> None:
    assert (metres(0.031), metres(0.0004), metres(0.0)) == ("0.031 m", "0.40 mm", "0.00 mm")


def test_the_timeline_draws_runs_with_and_without_commands(tmp_path: Path) -> None:
    starts = [(-2.0, 0.5, 0.7), (1.0, 1.0, 0.0)]
    timelines = [{"pose_time": np.linspace(10.0, 12.0, 50),
                  "commands": np.array([[10.0, 1.0, -2.0], [11.0, 1.0, 0.5]])},
                 {"pose_time": np.linspace(20.0, 21.0, 50), "commands": np.zeros((0, 3))}]
    plot_timeline(tmp_path / "timeline.png", [_run(s, 0.01) for s in starts],
                  [_path(s) for s in starts], timelines)
    assert imread(tmp_path / "timeline.png").shape[0] > 500


def test_sensor_coordinates_carry_their_units() -> None:
    assert sensor_axis_labels("H1") == ["s1 = x (m)", "s2 = y (m)", "s3 = theta (rad)"]
    assert sensor_axis_labels("H2")[0] == "s1 = sinh(y) (no unit)"
    assert sensor_axis_labels("camera")[0] == "s1 = u, image column (px)"
    assert sensor_axis_labels("[y, x * 2, theta]")[:2] == ["s1 = y (m)", "s2 = x * 2 (no unit)"]
