"""Run the thesis's simulated experiments and tabulate them beside the thesis's figures.

    python tools/reproduce_thesis.py [--out DIR] [--markdown FILE]

Each row is a real `zccm launch` of a deployment in deployments/, with its report.json read
back; nothing here computes a result of its own.
"""

from __future__ import annotations

import argparse
import math
import statistics
from pathlib import Path

from launching import ROOT, finish_table, launch

THESIS = {  # max E_phi3 (m) and final distance (m), from the thesis presentation
    "H1": {"max_error": 0.014, "final_distance": 0.0114, "observations": 179},
    "H2": {"max_error": 0.076, "final_distance": None, "observations": 179},
    "H3": {"max_error": 0.236, "final_distance": None, "observations": 179},
}
# Smooth invertible maps the defaults were not chosen on, of about H3's strength
UNSEEN_MAPS = [
    "[x + 0.4*tanh(y), y + 0.1*x**2 + 0.1*x, theta + 0.15*y]",
    "[exp(0.5*x) + 0.2*y, sinh(0.6*y) - 0.1*x, arctan(2*theta)]",
    "[x - 0.3*y**2, y + 0.3*sin(x), theta**3 + theta]",
]


def circle_starts(radius: float = 2.0, count: int = 8) -> str:
    """Start poses around the origin, facing it turned by pi/4 alternately left and right."""
    starts = []
    for k in range(count):
        angle = 2 * math.pi * k / count
        x, y = radius * math.cos(angle), radius * math.sin(angle)
        heading = math.atan2(-y, -x) + (math.pi / 4 if k % 2 == 0 else -math.pi / 4)
        heading = math.atan2(math.sin(heading), math.cos(heading))
        starts.append(f"[{x:.4f}, {y:.4f}, {heading:.4f}]")
    return "experiment.starts=[" + ", ".join(starts) + "]"


NOISE = ["sensor.noise=0.01", "pioneer.odometry_noise=0.0075"]
MIXED_HEADING = "[x, y + 0.3*sin(x), theta + 0.3*sin(x)]"  # heading mixed into position
OWN_MIXED = "[x + 0.1*y**2, y + 0.2*sin(theta), theta - 0.2*x]"  # and one of ours
SEEDS = range(1, 11)


def seeded(k: int) -> list[str]:
    return [*NOISE, f"sensor.seed={k}", f"pioneer.seed={k}"]


RUNS = [
    ("H1", "thesis_h1.yaml", []),
    ("H2", "thesis_h2.yaml", []),
    ("H3", "thesis_h3.yaml", []),
    # unequal wheels on the default plans: no flag, a P3-DX's 0.33 m axle
    ("H1, R = 1.5", "thesis_h1.yaml", ["pioneer.wheel_radius_ratio=1.5"]),
    ("H1, R = 1.8", "thesis_h1.yaml", ["pioneer.wheel_radius_ratio=1.8"]),
    *[(f"{name}, R = {r}", "thesis_h1.yaml", [f"sensor.map={m}", f"pioneer.wheel_radius_ratio={r}"])
      for name, m in (("heading mixed in", MIXED_HEADING), ("our mixed map", OWN_MIXED))
      for r in (1.5, 1.8)],
    ("H1, R = 1.5, axle 2 m (thesis_wheels.yaml)", "thesis_wheels.yaml", []),
    *[(f"H1, 1 % sensor noise, MobileSim odometry noise, seed {k}", "thesis_h1.yaml", seeded(k))
      for k in SEEDS],
    *[(f"H2, 1 % sensor noise, MobileSim odometry noise, seed {k}", "thesis_h2.yaml", seeded(k))
      for k in SEEDS],
    *[(f"unseen map {m}", "thesis_h1.yaml", [f"sensor.map={m}"]) for m in UNSEEN_MAPS],
    ("H1, 8 starts on a circle of 2 m", "thesis_h1.yaml", [circle_starts()]),
    ("H2, 8 starts on a circle of 2 m", "thesis_h2.yaml", [circle_starts()]),
    ("H3, 8 starts on a circle of 2 m", "thesis_h3.yaml", [circle_starts()]),
]


def fixed(value: float) -> str:
    return f"{value:.4f}" if value >= 1e-4 else f"{value:.1e}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "thesis")
    parser.add_argument("--markdown", type=Path, help="also write the table here")
    parser.add_argument("--only", nargs="*", help="labels to run (default: all)")
    args = parser.parse_args()
    lines = ["| experiment | observations (stage 1 + 2; fitted) | max E_phi3 (m) |"
             " thesis max E_phi3 | max abs(phi - z) (all axes) | final distance (m) |"
             " thesis final distance | success | wall time (s) |",
             "|---|---:|---:|---:|---:|---:|---:|---|---:|"]
    seeds: dict[str, list[float]] = {}
    for index, (label, plan, overrides) in enumerate(RUNS):
        if args.only and label not in args.only:
            continue
        out = args.out / "".join(c for c in label if c.isalnum() or c in "._")
        report, wall = launch(ROOT / "deployments" / plan, overrides, out, 17900 + index)
        thesis = THESIS.get(label, {})
        o = report["observations"]
        distances = ", ".join(f"{r['final_distance']:.4f}" for r in report["runs"])
        t_error = thesis.get("max_error")
        t_distance = thesis.get("final_distance")
        fit = report["fit"]
        lines.append(
            f"| {label} | {o['total']} ({o['stage1']} + {o['stage2']}; {fit['observations']}) |"
            f" {fixed(fit['max_error_axes'][2])} | {t_error if t_error is not None else '-'} |"
            f" {fixed(fit['max_error'])} |"
            f" {distances} | {t_distance if t_distance is not None else '-'} |"
            f" {'yes' if report['success'] else 'no'} | {wall:.1f} |")
        print(lines[-1], flush=True)
        if "seed" in label:
            seeds.setdefault(label.split(",")[0], []).append(
                max(r["final_distance"] for r in report["runs"]))
    lines.append("")
    for name, distances in seeds.items():  # the seeded noise rows, summed up
        ok = sum(d < 0.05 for d in distances)
        lines.append(f"{name} with noise: {ok} of {len(distances)} within 0.05 m, median "
                     f"{statistics.median(distances):.4f} m, worst "
                     f"{max(distances):.4f} m")
    finish_table(lines, args.markdown)


if __name__ == "__main__":
    main()
