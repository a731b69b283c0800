"""The camera path through Zenoh: a video file into the detector, and a whole camera run."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.conftest import PLANS, ROOT, Processes, read_launch
from zccm.sim.camera import PinholeCamera
from zccm.sim.render import Renderer


def test_the_camera_reads_a_video_file_into_the_detector(procs: Processes,
                                                         tmp_path: Path) -> None:
    camera = PinholeCamera(width=640, height=360)
    renderer = Renderer(camera, seed=4)
    video = tmp_path / "beacon.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (640, 360))
    for k in range(30):
        writer.write(renderer.render(np.array([-1.0 + 0.05 * k, 0.2, 0.1])))
    writer.release()
    plan = tmp_path / "video.yaml"
    plan.write_text((PLANS / "video.yaml.in").read_text().replace("@VIDEO@", str(video)))
    result = procs.run("launch", str(plan), "--out", str(tmp_path), "--duration", "60",
                       cwd=PLANS)
    assert result.returncode == 0, result.stderr[-3000:]
    assert read_launch(tmp_path)["instances"]["camera"]["result"] == {"frames": 30}
    counts = json.loads((tmp_path / "detector.json").read_text())
    assert counts == {"frames": 30, "detections": 30, "no_detection": 0, "undecodable": 0}


def test_a_camera_that_does_not_open_is_a_clear_error(procs: Processes, tmp_path: Path) -> None:
    plan = tmp_path / "video.yaml"
    plan.write_text((PLANS / "video.yaml.in").read_text().replace("@VIDEO@", "no-such.avi"))
    result = procs.run("launch", str(plan), "--out", str(tmp_path), "--duration", "10",
                       cwd=PLANS)
    assert "camera source 'no-such.avi' does not open" in result.stderr


@pytest.mark.slow
def test_a_small_camera_experiment_learns_and_reaches_the_origin(procs: Processes,
                                                                 tmp_path: Path) -> None:
    plan = tmp_path / "camera.yaml"  # the shipped plan at a ninth of the pixels, 6x wall
    text = (ROOT / "deployments" / "thesis_camera.yaml").read_text()
    plan.write_text(text.replace("rate: 2,", "rate: 6,"))
    result = procs.run("launch", str(plan),
                       "--set", "camera.width=640", "--set", "camera.height=360",
                       "--set", "experiment.starts=[[-2.0, 0.5, 0.785398]]",
                       "--out", str(tmp_path), timeout=400)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["sensor_map"] == "camera"
    assert report["observations"]["total"] <= 179
    [run] = report["runs"]
    assert run["converged"] and run["final_distance"] < 0.05, run
    assert 0.1 <= run["observation_age_s"] < 0.3  # the camera's latency, carried by the stamps
    assert (tmp_path / "camera_view.png").stat().st_size > 50_000
