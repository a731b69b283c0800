"""A fleet run's report and figure, as plain functions of what the monitor collected."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .report import pyplot


def clearance(paths: dict[str, np.ndarray], boxes: list[tuple[float, float, float]],
              radius: float) -> float | None:
    """The least gap between a robot's disc and an obstacle, or another robot's disc, over
    the run (m); None with fewer than two things to keep apart."""
    gaps: list[float] = []
    for path in paths.values():
        for x, y, side in boxes:
            outside = np.maximum(np.abs(path[:, 1:3] - (x, y)) - side / 2, 0.0)
            gaps.append(float(np.hypot(*outside.T).min()) - radius)
    names = sorted(paths)
    for i, first in enumerate(names):
        for second in names[i + 1:]:
            a, b = paths[first], paths[second]
            count = min(len(a), len(b))
            gaps.append(float(np.hypot(*(a[:count, 1:3] - b[:count, 1:3]).T).min())
                        - 2 * radius)
    return round(min(gaps), 4) if gaps else None


def plot_fleet(path: Path, paths: dict[str, np.ndarray], boxes: list[tuple[float, float, float]],
               snapshots: list[float],
               errors: tuple[np.ndarray, np.ndarray] | None, title: str) -> None:
    """The robots' paths with the obstacles and the formation's shape at the snapshot
    instants; beside it, with a virtual structure, the formation error against time."""
    plt = pyplot()
    columns = 2 if errors is not None else 1
    figure, axes = plt.subplots(1, columns, figsize=(6.5 * columns, 5.5), squeeze=False)
    plane = axes[0][0]
    for x, y, side in boxes:
        plane.add_patch(plt.Rectangle((x - side / 2, y - side / 2), side, side,
                                      color="0.4"))
    start = min(float(p[0, 0]) for p in paths.values()) if paths else 0.0
    for name, rows in sorted(paths.items()):
        plane.plot(rows[:, 1], rows[:, 2], lw=1.2, label=name)
    for index, moment in enumerate(snapshots):
        at = []
        for rows in paths.values():
            k = int(np.searchsorted(rows[:, 0], start + moment))
            if k < len(rows):
                at.append(rows[k, 1:3])
        if len(at) > 1:
            corners = np.array([*at, at[0]])
            plane.plot(corners[:, 0], corners[:, 1], "k--", lw=0.8, alpha=0.4 + 0.5 * index
                       / max(1, len(snapshots) - 1))
            plane.annotate(f"t = {moment:g} s", corners[0], fontsize=7)
    plane.set_xlabel("x (m)")
    plane.set_ylabel("y (m)")
    plane.set_aspect("equal", adjustable="datalim")
    plane.grid(True, alpha=0.3)
    plane.set_title(f"{title}: paths (true pose), shapes dashed")
    if len(paths) <= 8:
        plane.legend(fontsize=7, loc="best")
    if errors is not None:
        times, mean = errors
        chart = axes[0][1]
        chart.plot(times - times[0], mean)
        chart.set_xlabel("time (s, simulated)")
        chart.set_ylabel("mean formation error (m)")
        chart.set_yscale("log")
        chart.grid(True, alpha=0.3)
        chart.set_title("distance of the robots from their places")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
