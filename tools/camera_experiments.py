"""The camera experiments of docs/results.md: relocating the camera, and what latency does.

    python tools/camera_experiments.py [--out DIR] [--markdown FILE]

Every row is a real `zccm launch` of deployments/thesis_camera.yaml with its report read back.
1. The plan as shipped: explore, fit, control from the four starts (its map is kept).
2. The camera panned and tilted as an operator would move a PTZ camera, with the old map.
3. The same new view, exploring again: no change of code or parameters.
4. Control from the first map at 100 and 300 ms of camera latency, with the observations
   carried to now from their capture stamps, and with the stamps ignored.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from launching import ROOT, finish_table, launch

PLAN = ROOT / "deployments" / "thesis_camera.yaml"
MOVED = ["camera.pan=0.12", "camera.tilt=0.58"]  # rad: from 0 and 0.6435


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "camera")
    parser.add_argument("--markdown", type=Path)
    args = parser.parse_args()
    base = args.out / "shipped"
    old_map = f"mapper.load={base / 'map.json'}"
    reuse = [old_map, "experiment.explore=false"]
    runs = [("as shipped: explore, then control", "shipped", []),
            ("camera moved, old map", "moved_old_map", [*MOVED, *reuse]),
            ("camera moved, explored again", "moved_explored", MOVED)]
    for latency in (0.1, 0.3):
        for stamps in (True, False):
            runs.append((f"latency {latency * 1000:.0f} ms, capture stamp "
                         f"{'used' if stamps else 'ignored'} (first map)",
                         f"latency{latency * 1000:.0f}_{'stamp' if stamps else 'nostamp'}",
                         [*reuse, f"camera.latency={latency}",
                          f"controller.use_capture_stamp={str(stamps).lower()}"]))
    lines = ["| run | observations | final distances (m) | success | mean observation age (s) |"
             " wall time (s) |", "|---|---:|---|---|---:|---:|"]
    for index, (label, folder, overrides) in enumerate(runs):
        report, wall = launch(PLAN, overrides, args.out / folder, 17800 + index)
        distances = ", ".join(f"{r['final_distance']:.4f}" for r in report["runs"])
        ages = [r["observation_age_s"] for r in report["runs"] if r["observation_age_s"]]
        age = sum(ages) / len(ages) if ages else float("nan")
        lines.append(f"| {label} | {report['observations']['total']} | {distances} |"
                     f" {'yes' if report['success'] else 'no'} | {age:.3f} | {wall:.0f} |")
        print(lines[-1], flush=True)
    finish_table(lines, args.markdown)


if __name__ == "__main__":
    main()
