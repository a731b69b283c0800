"""The thesis station at 5K raw: SimCamera (5120x2880 bgr8, no JPEG, 15 fps asked) and the
beacon detector, watching a PioneerSim, with the deployment clock at 1x.

    python tools/bench/camera_5k.py [--seconds S] [--json FILE]

Three layouts in the same run: camera and detector in separate processes of one host with
shared memory (the default), the same with shared memory off (``shared_memory: false`` in a
domain file: frames over loopback TCP), and both in one process (no transport at all: the
ceiling). Reported per layout: frames the camera published per second, frames the detector
handled per second (its sink is latest-only: what it skips is counted as superseded), and the
camera's shared-memory counters, all from launch.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

PLAN = """name: camera5k
clock: {{source: pioneer, rate: 1, step: 0.01}}
instances:
  pioneer: {{type: PioneerSim, node: robot}}
  camera:
    type: SimCamera
    node: camera_pc
    attributes: {{width: 5120, height: 2880, fps: 15, raw: true, latency: 0.0}}
  detector: {{type: BeaconDetector, node: {detector_node}}}
connections:
  - {{from: pioneer.pose, to: camera.pose}}
  - {{from: camera.image, to: detector.image}}
"""
LAYOUTS = {"two processes, shared memory": ("detector_pc", True),
           "two processes, network": ("detector_pc", False),
           "one process": ("camera_pc", True)}


def one(detector_node: str, shared: bool, seconds: float, port: int) -> dict[str, float]:
    env = dict(os.environ, ZCCM_PORT=str(port))
    with tempfile.TemporaryDirectory() as scratch:
        plan = Path(scratch) / "camera5k.yaml"
        plan.write_text(PLAN.format(detector_node=detector_node))
        command = [sys.executable, "-m", "zccm", "launch", str(plan), "--out", scratch,
                   "--duration", str(seconds)]
        if not shared:
            domain = Path(scratch) / "domain.yaml"
            domain.write_text("shared_memory: false\n")
            command += ["--domain", str(domain)]
        result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
        launched = Path(scratch) / "launch.json"
        if not launched.exists():
            raise SystemExit(f"the launch failed:\n{result.stderr[-3000:]}")
        instances = json.loads(launched.read_text())["instances"]
    camera, detector = instances["camera"]["counters"], instances["detector"]["counters"]
    frames = camera["sent"] - _models(seconds)
    return {"camera_fps": frames / seconds, "detector_fps": detector["received"] / seconds,
            "superseded": detector["superseded"], "shm_sent": camera["shm_sent"],
            "shm_fallbacks": camera["shm_fallbacks"]}


def _models(seconds: float) -> int:
    """The camera's CameraModel messages, one a second besides its frames."""
    return int(seconds) + 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = {name: one(node, shared, args.seconds, 18700 + k)
            for k, (name, (node, shared)) in enumerate(LAYOUTS.items())}
    print("| layout | camera fps (of 15) | detector fps | superseded | through shm |"
          " fell back |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, r in rows.items():
        print(f"| {name} | {r['camera_fps']:.1f} | {r['detector_fps']:.1f} |"
              f" {r['superseded']} | {r['shm_sent']} | {r['shm_fallbacks']} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
