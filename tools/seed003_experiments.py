"""Seed 003's two wheeled cases, as its figures 2 and 4b: algorithms/reduced_adaptive.py on
sim/dynamics.py, no Zenoh (the plan thesis_h1_seed003.yaml is the same law through it).

    python tools/seed003_experiments.py [--json F] [--figures DIR]

- Figure 2: the two wheel robot (m = J = 10) from four starts to the origin by Algorithm 1,
  the seed's gains, 2 ms sampling, a 10 s plan; and the same gains on robots of other mass.
- Figure 4b: the three wheel vehicle (l = 1, m = I_f = I_r = 10) from (10, 10, 0, 0) by
  Algorithm 3 with the wheelbase guessed 1.2 and 0.8 (a = 10), trajectories of 6 s; and the
  same with 10 s trajectories, to show what the plan's pace does to the estimate.
- Figure 6c: the space robot (J = 20, l1 = l2 = 1, m1 = m2 = 10) turned from 0 to 20 degrees
  by loops of its arm (algorithms/geometric_phase.py), P known and guessed at half.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from zccm.algorithms.geometric_phase import space_robot_run
from zccm.algorithms.reduced_adaptive import two_wheel_run, vehicle_run

ROOT = Path(__file__).resolve().parent.parent
STARTS = [(-4.0, 2.0, 0.0), (-3.0, -2.0, 0.6), (3.0, 1.5, 0.0), (-2.0, 0.5, math.pi / 4)]
VEHICLE_START = (10.0, 10.0, 0.0, 0.0)


def two_wheel_rows(runs: dict[tuple[float, ...], dict]) -> list[dict]:
    rows = []
    for start, run in runs.items():
        final = run["pose"][-1]
        tracking = np.hypot(*(run["pose"][:, :2] - run["plan"][:, :2]).T)
        rows.append({"start": list(start), "final_distance_m": round(math.hypot(*final[:2]), 4),
                     "final_heading_rad": round(float(final[2]), 4),
                     "tracking_error_max_m": round(float(tracking.max()), 4)})
    return rows


def vehicle_rows(guess: float, duration: float) -> tuple[dict, dict]:
    run = vehicle_run(np.array(VEHICLE_START), length_guess=guess, duration=duration)
    legs = []
    for leg in run["legs"]:
        end = np.asarray(leg["end"])
        legs.append({"wheelbase_used": round(leg["length_used"], 4),
                     "end": end.round(4).tolist(),
                     "distance_m": round(math.hypot(*end[:2]), 4)})
    return {"guess": guess, "duration_s": duration, "trajectories": legs,
            "wheelbase_estimate_after": round(float(run["length_estimate"]), 4),
            "ended": run["ended"]}, run


def panels():  # type: ignore[no-untyped-def]
    """A figure of two panels, drawn off screen."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(1, 2, figsize=(10, 4))


def save(fig, paths, path: Path, goal: bool = True) -> None:  # type: ignore[no-untyped-def]
    """The goal on the paths' panel, and the figure written."""
    import matplotlib.pyplot as plt

    if goal:
        paths.plot(0, 0, "k*", ms=10)
    paths.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def one_after_another(legs: list[dict]) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(index, samples, their times) of trajectories run one after the other, 2 ms apart."""
    out, offset = [], 0.0
    for n, leg in enumerate(legs):
        samples = np.asarray(leg["path"])
        t = offset + np.arange(len(samples)) * 0.002
        offset = t[-1]
        out.append((n, samples, t))
    return out


def figure_2(runs: dict[tuple[float, ...], dict], path: Path) -> None:
    fig, (paths, coords) = panels()
    for k, (start, run) in enumerate(runs.items()):
        pose, plan, t = run["pose"], run["plan"], run["t"]
        paths.plot(plan[:, 0], plan[:, 1], color=f"C{k}", lw=0.8, ls="--")
        paths.plot(pose[:, 0], pose[:, 1], color=f"C{k}", label=f"from {start[:2]}")
        coords.plot(t, pose[:, 0], color=f"C{k}")
        coords.plot(t, pose[:, 1], color=f"C{k}", ls=":")
    paths.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
              title="two wheel robot, Algorithm 1 (dashed: plan)")
    coords.set(xlabel="t (s)", ylabel="x (solid), y (dotted) (m)", title="x and y against time")
    save(fig, paths, path)


def figure_4b(runs: dict[float, dict], path: Path) -> None:
    fig, (paths, coords) = panels()
    for k, (guess, run) in enumerate(runs.items()):
        style = "-" if k == 0 else "--"
        for n, path_, t in one_after_another(run["legs"]):
            label = f"l-hat(0) = {guess}" if n == 0 else None
            paths.plot(path_[:, 0], path_[:, 1], color=f"C{k}", ls=style, label=label)
            paths.plot(*path_[-1, :2], "o", color=f"C{k}", ms=4)
            coords.plot(t, path_[:, 0], color=f"C{k}", ls=style)
            coords.plot(t, path_[:, 1], color=f"C{k}", ls=style, alpha=0.5)
    paths.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
              title="three wheel vehicle, Algorithm 3 (dots: each trajectory's end)")
    coords.set(xlabel="t (s)", ylabel="x, y (faint) (m)", title="x and y against time")
    save(fig, paths, path)


def figure_6c(runs: dict[float, dict], path: Path) -> None:
    fig, (platform, arm) = panels()
    for k, (guess, run) in enumerate(runs.items()):
        for n, samples, t in one_after_another(run["legs"]):
            angles = np.degrees(samples)
            platform.plot(t, angles[:, 0], color=f"C{k}",
                          label=f"P guessed at {guess:g} of its value" if n == 0 else None)
            arm.plot(angles[:, 1], angles[:, 2], color=f"C{k}", lw=0.8)
    platform.axhline(20.0, color="k", lw=0.8, ls="--")
    platform.set(xlabel="t (s)", ylabel="platform phi (degrees)",
                 title="space robot, Algorithm 4: the platform")
    arm.set(xlabel="shoulder theta1 (degrees)", ylabel="elbow theta2 (degrees)",
            title="the arm's loops")
    save(fig, platform, path, goal=False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", type=Path, help="write the figures' numbers here")
    parser.add_argument("--figures", type=Path, default=ROOT / "docs" / "images" / "seed003")
    args = parser.parse_args()
    started = time.perf_counter()
    runs = {start: two_wheel_run(np.array(start)) for start in STARTS}
    results: dict[str, object] = {"figure_2": two_wheel_rows(runs)}
    other = {}
    for m in (2.0, 30.0):
        final = two_wheel_run(np.array(STARTS[3]), m=m, J=m)["pose"][-1]
        other[f"m = J = {m:g}"] = round(math.hypot(*final[:2]), 4)
    results["figure_2_other_robots_from_the_thesis_start"] = other
    vehicles, vehicle_runs = [], {}
    for duration in (6.0, 10.0):
        for guess in (1.0, 1.2, 0.8):  # the wheelbase known, then the seed's two guesses
            row, run = vehicle_rows(guess, duration)
            vehicles.append(row)
            if duration == 6.0 and guess != 1.0:
                vehicle_runs[guess] = run
    results["figure_4b"] = vehicles
    space_runs = {guess: space_robot_run(guess=guess) for guess in (1.0, 0.5)}
    results["figure_6c"] = [
        {"guess": guess, "trajectories": [
            {"loops": leg["loops"], "elbow_deg": round(math.degrees(leg["elbow"]), 2),
             "platform_deg": round(math.degrees(leg["end"][0]), 4)} for leg in run["legs"]],
         "parameters_after": np.round(run["parameters"], 4).tolist(),
         "true_parameters": run["true_parameters"]} for guess, run in space_runs.items()]
    args.figures.mkdir(parents=True, exist_ok=True)
    figure_2(runs, args.figures / "figure2_two_wheel.png")
    figure_4b(vehicle_runs, args.figures / "figure4b_vehicle.png")
    figure_6c(space_runs, args.figures / "figure6c_space_robot.png")
    results["wall_s"] = round(time.perf_counter() - started, 1)
    text = json.dumps(results, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")


if __name__ == "__main__":
    main()
