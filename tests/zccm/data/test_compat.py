"""What this release made must still be read: a recording made by release 0.1, whose channels
carry the wire names that followed the folders (``zccm.interfaces.thesis.Pose2D``)."""

from __future__ import annotations

import json
import signal
from pathlib import Path

from tests.conftest import PLANS, ROOT, Processes, read_launch, wait_for

OLD = ROOT / "tests" / "data" / "recorded_v0_1.mcap"


def test_a_release_0_1_recording_still_shows_in_info(procs: Processes) -> None:
    info = procs.run("info", str(OLD))
    assert info.returncode == 0, info.stderr
    assert "2515 messages" in info.stdout and "complete" in info.stdout
    assert "zccm.interfaces.thesis.SensorObservation" in info.stdout
    assert "foxglove.PoseInFrame" in info.stdout and "foxglove.CompressedImage" in info.stdout


def test_a_release_0_1_recording_replays_into_todays_sinks(procs: Processes,
                                                          tmp_path: Path) -> None:
    launch = procs.start("launch", str(PLANS / "observer.yaml"), "--out", str(tmp_path))
    wait_for(lambda: procs.active() > 0)
    old = "zccm/thesis-camera"
    replay = procs.run("replay", str(OLD), "--rate", "0",
                       "--topics", "detector/observation", "--topics", "pioneer/pose",
                       "--remap", f"{old}/detector/observation=zccm/observer/listener/observation",
                       "--remap", f"{old}/pioneer/pose=zccm/observer/listener/pose")
    assert replay.returncode == 0, replay.stderr
    assert "published 617 messages" in replay.stderr and "skipped" not in replay.stderr
    wait_for(lambda: '"received": 617' in procs.run("call", "listener.@admin.counters").stdout)
    launch.send_signal(signal.SIGINT)
    launch.communicate(timeout=30)
    assert json.loads((tmp_path / "listener.json").read_text()) == {"observation": 17,
                                                                   "pose": 600}
    assert read_launch(tmp_path)["instances"]["listener"]["counters"]["dropped"] == 0
