"""The whole H1 experiment through Zenoh: seven instances on two nodes, sim time, a report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import ROOT, Processes
from zccm.data.mcapfile import summarise


@pytest.mark.slow
def test_h1_experiment_reproduces_the_thesis(procs: Processes, tmp_path: Path) -> None:
    recording = tmp_path / "run.mcap"
    result = procs.run("launch", str(ROOT / "deployments" / "thesis_h1.yaml"),
                       "--out", str(tmp_path), "--record", str(recording), timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["deployment"] == "thesis-h1" and report["sensor_map"] == "H1"
    observations = report["observations"]
    assert observations["total"] == observations["stage1"] + observations["stage2"] <= 179
    assert observations["stage2"] == 125
    assert report["fit"]["max_error"] <= 0.014  # the thesis's max E_phi for H1
    [run] = report["runs"]
    assert run["start"] == [-2.0, 0.5, 0.785398]
    assert run["converged"] and run["final_distance"] <= 0.0114  # the thesis's figure
    assert report["success"] is True
    for figure in ("trajectory.png", "sensor_space.png", "timeline.png"):
        assert (tmp_path / figure).stat().st_size > 10_000
    assert (tmp_path / "map.json").exists()
    assert "progress explorer:" in result.stderr and "stage 2: exploring" in result.stderr

    # The recording: Foxglove's frames and logs beside the data, and the exploration's
    # dataset replayed into a fresh mapper gives the same map, byte for byte.
    channels = {c.topic: c for c in summarise(recording).channels.values()}
    pose, frame = channels["zccm/thesis-h1/pioneer/pose"], channels[
        "zccm/thesis-h1/pioneer/pose/tf"]  # the robot's frame for Foxglove's 3D panel
    assert frame.schema == "foxglove.FrameTransform" and frame.count == pose.count
    assert channels["zccm/thesis-h1/explorer/@admin/event/log"].schema == "foxglove.Log"
    refit = tmp_path / "refit"
    result = procs.run("replay", str(recording), "--replace", "pioneer,odometry,sensor",
                       "--replace", "explorer", "--replace", "controller,experiment",
                       "--topics", "explorer/dataset",
                       "--rate", "0", "--linger", "2", "--out", str(refit), timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    assert (refit / "map.json").read_bytes() == (tmp_path / "map.json").read_bytes()

    # The saved map drives the robot again, with no exploration, from another start.
    again = tmp_path / "again"
    result = procs.run("launch", str(ROOT / "deployments" / "thesis_h1.yaml"),
                       "--set", f"mapper.load={tmp_path / 'map.json'}",
                       "--set", "experiment.explore=false",
                       "--set", "experiment.starts=[[-1.5, -0.4, -0.3]]",
                       "--out", str(again), timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((again / "report.json").read_text())
    assert report["observations"]["total"] == 0 and report["fit"] is None
    assert report["success"] is True, report["runs"]

    # And stepping: the law in discrete time, one timed move of 0.1 s per observation.
    stepping = tmp_path / "stepping"
    result = procs.run("launch", str(ROOT / "deployments" / "thesis_h1.yaml"),
                       "--set", f"mapper.load={tmp_path / 'map.json'}",
                       "--set", "experiment.explore=false", "--set", "controller.step=0.1",
                       "--set", "experiment.starts=[[-1.5, -0.4, -0.3]]",
                       "--out", str(stepping), timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((stepping / "report.json").read_text())
    assert report["success"] is True, report["runs"]
    launched = json.loads((stepping / "launch.json").read_text())["instances"]
    assert launched["controller"]["counters"]["sent"] >= 10  # a move per step, not one held


def test_a_bad_sensor_map_is_refused_before_launch(procs: Processes, tmp_path: Path) -> None:
    result = procs.run("launch", str(ROOT / "deployments" / "thesis_h1.yaml"),
                       "--set", "sensor.map=[x, y, os.system(1)]", "--out", str(tmp_path))
    assert result.returncode == 2
    assert "--set sensor.map" in result.stderr and "is not allowed" in result.stderr
    assert "Traceback" not in result.stderr
    missing = procs.run("launch", str(ROOT / "deployments" / "thesis_h1.yaml"),
                        "--set", "mapper.load=no-such-map.json", "--out", str(tmp_path))
    assert missing.returncode == 2 and "no-such-map.json: cannot read a map" in missing.stderr


@pytest.mark.slow
def test_the_reference_controllers_drive_the_plans(procs: Processes, tmp_path: Path) -> None:
    """The known-model controller on odometry, and seed 002's adaptive tracker through an
    overhead camera of unknown scale: each in place of the Controller, no exploration."""
    for plan, starts, within, lead in (
            # from (1.5, -1, 2.8) the known model ends 0.2 to 5.3 mm away (12 launches): where
            # within the clock's lead each command lands moves it by a few mm. On a busy
            # machine the plan's lead (5 steps) let one launch in 8 end 27 mm away, its law
            # out of time before the robot got there; with 2 steps, 8 of 8 ended within 3.2 mm
            ("thesis_h1_known.yaml", "[[-2, 0.5, 0.785398], [1.5, -1.0, 2.8]]", 0.01, "0.02"),
            # the adaptive tracker from (1.5, 1, -0.4): 0.4 to 8.2 mm beside three spinners
            # with the plan's lead, 0.3 to 5.1 mm with 2 steps; on the exact clock 0.37 mm
            # every time, however loaded the machine
            ("thesis_overhead_adaptive.yaml", "[[-2, 0.5, 0.785398], [1.5, 1.0, -0.4]]", 0.005,
             "0")):
        out = tmp_path / plan
        lead_args = ["--set", f"clock.lead={lead}"] if lead else []
        result = procs.run("launch", str(ROOT / "deployments" / plan), "--set",
                           f"experiment.starts={starts}", *lead_args, "--out", str(out),
                           timeout=120)
        assert result.returncode == 0, result.stderr[-3000:]
        assert "warning" not in result.stderr  # the unexplored plan leaves nothing unconnected
        report = json.loads((out / "report.json").read_text())
        assert report["observations"]["total"] == 0
        assert [r["final_distance"] < within for r in report["runs"]] == [True, True], report


@pytest.mark.slow
def test_seed_003s_controller_drives_the_pioneer_by_its_torques(procs: Processes,
                                                                tmp_path: Path) -> None:
    """Algorithm 1 through the framework: the plan's torques reach the dynamic Pioneer at
    every step of the exact clock. Sampled every 4 ms over a 2 s plan to spare the suite
    (in-process 10.3 mm; the seed's 2 ms and 10 s, 8.9 mm, are the plan's own)."""
    result = procs.run("launch", str(ROOT / "deployments" / "thesis_h1_seed003.yaml"),
                       "--set", "controller.duration=2", "--set", "controller.settle=0.5",
                       "--set", "pioneer.rate=250", "--set", "clock.step=0.004",
                       "--out", str(tmp_path), timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    [run] = json.loads((tmp_path / "report.json").read_text())["runs"]
    assert run["converged"] and run["final_distance"] < 0.015, run


@pytest.mark.slow
def test_the_space_robots_arm_turns_its_platform_through_the_framework(
        procs: Processes, tmp_path: Path) -> None:
    """seed003_space_robot.yaml, one loop of the arm (a 9 degree goal) in 5 s, every 4 ms of
    the exact clock: the platform where the same law brings it in-process (8.95 degrees)."""
    result = procs.run("launch", str(ROOT / "deployments" / "seed003_space_robot.yaml"),
                       "--set", "controller.goal=0.157", "--set", "controller.loop_time=5",
                       "--set", "controller.settle=0.5", "--set", "robot.rate=250",
                       "--set", "clock.step=0.004",
                       "--out", str(tmp_path), timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    [controller] = [i for name, i in json.loads((tmp_path / "launch.json").read_text())[
        "instances"].items() if name == "controller"]
    assert abs(controller["result"]["platform_deg"] - 9.0) < 0.25, controller["result"]
