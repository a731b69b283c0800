"""Beacon detector speed and accuracy on one core, at 1920x1080 and 5120x2880.

    python tools/bench/detector.py [--frames N] [--json FILE]

Frames are rendered along a path the robot could drive and JPEG-encoded (quality 90) first;
then, with OpenCV held to one thread, the script times per frame: the baseline of a single
whole-frame HSV conversion (what any colour detector must at least do without a window),
decoding alone, detection alone (window tracking) and decode + detection, as the
BeaconDetector component runs them (JPEGs wider than 2560 px decode at half size). Accuracy is
the distance of each disc's detected centroid from the renderer's projection of its centre.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

from zccm.algorithms.beacon import BeaconFinder
from zccm.components.images import decode, encode, to_full_size
from zccm.sim.camera import PinholeCamera
from zccm.sim.render import Renderer, beacon_view

MAX_DECODE_WIDTH = 2560  # the component's default


def timed(work, items) -> list[float]:
    times = []
    for item in items:
        started = time.perf_counter()
        work(item)
        times.append(time.perf_counter() - started)
    return times


def measure(width: int, height: int, count: int) -> dict:
    camera = PinholeCamera(width=width, height=height)
    renderer = Renderer(camera, seed=7)
    poses = [np.array([-2.0 + 4.0 * k / count, 0.6 * np.sin(3 * k / count), 0.5 - k / count])
             for k in range(count)]
    images = [encode(renderer.render(pose), 0.0) for pose in poses]
    full = [cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_COLOR)
            for image in images]
    hsv_pass = timed(lambda frame: cv2.cvtColor(frame, cv2.COLOR_BGR2HSV), full)
    decoded = [decode(image, MAX_DECODE_WIDTH) for image in images]
    decode_only = timed(lambda image: decode(image, MAX_DECODE_WIDTH), images)
    detector = BeaconFinder()
    detector.detect(decoded[0][0])  # the first frame searches the whole frame; then tracking
    found = []
    detect_only = timed(lambda item: found.append(detector.detect(item[0])), decoded[1:])
    detector.reset()
    detector.detect(decoded[0][0])
    both = timed(lambda image: detector.detect(decode(image, MAX_DECODE_WIDTH)[0]), images[1:])
    errors, misses = [], 0
    for (_, scale), pose, detection in zip(decoded[1:], poses[1:], found, strict=True):
        if detection is None:
            misses += 1
            continue
        truth = beacon_view(camera, pose)
        errors += [float(np.linalg.norm(to_full_size(detection.front, scale) - truth.front)),
                   float(np.linalg.norm(to_full_size(detection.rear, scale) - truth.rear))]
    median = statistics.median
    return {
        "resolution": f"{width}x{height}", "frames": count, "decode_scale": decoded[0][1],
        "jpeg_kb": median(len(image.data) for image in images) / 1024,
        "hsv_pass_ms": median(hsv_pass) * 1e3, "decode_ms": median(decode_only) * 1e3,
        "detect_ms": median(detect_only) * 1e3, "decode_detect_ms": median(both) * 1e3,
        "fps_detect": 1 / median(detect_only), "fps_decode_detect": 1 / median(both),
        "fps_hsv_pass": 1 / median(hsv_pass),
        "median_error_px": median(errors), "p95_error_px": float(np.percentile(errors, 95)),
        "misses": misses,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    rows = [measure(1920, 1080, args.frames), measure(5120, 2880, args.frames)]
    print("| resolution | whole-frame HSV pass ms (fps) | decode ms | detect ms (fps) |"
          " decode + detect ms (fps) | ratio to the HSV pass, excl. / incl. decode |"
          " median / p95 error px | misses |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['resolution']} (decode 1/{r['decode_scale']}) |"
              f" {r['hsv_pass_ms']:.1f} ({r['fps_hsv_pass']:.0f}) | {r['decode_ms']:.1f} |"
              f" {r['detect_ms']:.2f} ({r['fps_detect']:.0f}) |"
              f" {r['decode_detect_ms']:.1f} ({r['fps_decode_detect']:.0f}) |"
              f" {r['fps_detect'] / r['fps_hsv_pass']:.1f}x /"
              f" {r['fps_decode_detect'] / r['fps_hsv_pass']:.2f}x |"
              f" {r['median_error_px']:.3f} / {r['p95_error_px']:.3f} | {r['misses']} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
