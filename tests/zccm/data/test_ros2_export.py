"""`zccm mcap export --ros2 | --rosbag2`, read back with the readers a ROS 2 user has: the
mcap ROS 2 decoder, and rosbags (deserialize, and convert to a ROS 1 bag)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tests.conftest import ROOT, InProcess, Processes
from tests.zccm.data.rosbags_check import converted_count, read_rosbag2
from zccm.data.ros2export import msgdef, with_twist
from zccm.model import ros2

OLD = ROOT / "tests" / "data" / "recorded_v0_1.mcap"  # a camera run of release 0.1


def test_a_camera_run_exports_to_standard_ros2_types(here: InProcess, tmp_path: Path) -> None:
    out = tmp_path / "ros2.mcap"
    result = here.run("mcap", "export", "--ros2", str(OLD), str(out))
    assert result.returncode == 0, result.stderr
    assert "17 sensor_msgs/msg/CompressedImage" in result.stdout
    with out.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        first: dict[str, object] = {}
        counts: dict[str, int] = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert "offered_qos_profiles" in channel.metadata  # the ros2 profile's
            assert message.log_time > 0
            counts[schema.name] = counts.get(schema.name, 0) + 1
            first.setdefault(channel.topic, decoded)
    assert counts["geometry_msgs/msg/PoseStamped"] == 600
    assert counts["nav_msgs/msg/Odometry"] == 599
    assert counts["tf2_msgs/msg/TFMessage"] == 599 + 1  # odom -> base_link, and the static
    assert counts["rosgraph_msgs/msg/Clock"] > 0
    image = first["/thesis_camera/camera/image"]
    assert image.format == "jpeg" and bytes(image.data[:2]) == b"\xff\xd8"
    assert image.header.frame_id == "camera"
    pose = first["/thesis_camera/pioneer/pose"]
    assert pose.header.frame_id == "world"
    assert math.isclose(pose.pose.orientation.w ** 2 + pose.pose.orientation.z ** 2, 1.0)
    odometry = first["/thesis_camera/odometry/estimate"]
    assert odometry.child_frame_id == "base_link" and len(odometry.pose.covariance) == 36
    [static] = first["/tf_static"].transforms
    assert (static.header.frame_id, static.child_frame_id) == ("world", "odom")
    [moving] = first["/tf"].transforms
    assert (moving.header.frame_id, moving.child_frame_id) == ("odom", "base_link")
    observation = first["/thesis_camera/detector/observation"]
    assert '"source":"camera"' in observation.data  # the rest as std_msgs/String JSON


def test_a_rosbag2_folder_reads_in_rosbags_and_converts_to_a_ros1_bag(
        here: InProcess, tmp_path: Path) -> None:
    bag = tmp_path / "camera_run"
    result = here.run("mcap", "export", "--rosbag2", str(OLD), str(bag))
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in bag.iterdir()) == ["camera_run_0.mcap", "metadata.yaml"]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["relative_file_paths"] == [
        "camera_run_0.mcap"]
    counts, kept = read_rosbag2(bag)
    assert counts == {t["topic_metadata"]["name"]: t["message_count"]
                      for t in info["topics_with_message_count"]}
    assert sum(counts.values()) == info["message_count"] == 3074
    assert counts["/tf_static"] == 1 and counts["/tf"] == 599
    assert kept["/clock"][0].__msgtype__ == "rosgraph_msgs/msg/Clock"
    assert converted_count(bag, tmp_path / "camera_run.bag") == 3074
    again = here.run("mcap", "export", "--rosbag2", str(OLD), str(bag))
    assert again.returncode == 2 and f"--rosbag2 {bag}: exists" in again.stderr


def test_a_simulated_run_exports_its_clock_frames_and_odometry(here: InProcess, procs: Processes,
                                                                tmp_path: Path) -> None:
    """H1 for a few seconds, its clock unpaced (rate max): every tick on /clock (all were
    once skipped: a recording leaves the tick's `rate: null` out), the frame tree, the
    odometry's twist."""
    recording = tmp_path / "h1.mcap"
    launched = procs.run("launch", str(ROOT / "deployments" / "thesis_h1.yaml"), "--duration",
                         "3", "--record", str(recording), "--out", str(tmp_path / "out"))
    assert launched.returncode == 0, launched.stderr[-2000:]
    bag = tmp_path / "h1_bag"
    exported = here.run("mcap", "export", "--rosbag2", str(recording), str(bag))
    assert exported.returncode == 0, exported.stderr
    counts, kept = read_rosbag2(bag)
    assert counts["/clock"] > 100 and counts["/thesis_h1/odometry/estimate"] == counts["/tf"]
    assert {(t.header.frame_id, t.child_frame_id) for m in kept["/tf_static"]
            for t in m.transforms} == {("world", "odom")}
    assert kept["/thesis_h1/sensor/observation"][0].__msgtype__ == "std_msgs/msg/String"


def test_export_needs_its_format(here: InProcess, tmp_path: Path) -> None:
    result = here.run("mcap", "export", str(OLD), str(tmp_path / "x.mcap"))
    assert result.returncode == 2 and "needs --ros2 (one .mcap) or --rosbag2" in result.stderr


def test_definitions_carry_what_they_use() -> None:
    text = msgdef("nav_msgs/msg/Odometry")
    for used in ("std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose",
                 "geometry_msgs/Twist", "geometry_msgs/Vector3"):
        assert f"MSG: {used}\n" in text
    assert text.count("MSG: geometry_msgs/Pose\n") == 1


def odometry(t: float, x: float, y: float, theta: float, variance: float) -> dict:
    covariance = [variance if i in (0, 4, 8) else 0.0 for i in range(9)]
    return {"header": ros2.header(t, "odom"), "child_frame_id": "base_link",
            "pose": {"pose": ros2.planar_pose(x, y, theta),
                     "covariance": ros2.planar_covariance(covariance)}}


def test_an_odometrys_twist_is_its_step_in_the_robots_frame() -> None:
    v, w, dt, heading = 0.5, 0.2, 0.5, math.pi / 2  # an arc: 0.5 m/s forward, turning left
    radius, turn = v / w, w * dt
    before = odometry(1.0, 0.0, 0.0, heading, 0.01)
    after = odometry(1.0 + dt, -radius * (1 - math.cos(turn)), radius * math.sin(turn),
                     heading + turn, 0.0125)
    twist = with_twist(after, before)["twist"]
    assert twist["twist"]["linear"]["x"] == pytest.approx(v)
    assert twist["twist"]["linear"]["y"] == pytest.approx(0.0, abs=1e-12)
    assert twist["twist"]["angular"]["z"] == pytest.approx(w)
    covariance = twist["covariance"]  # the pose's growth over the step squared
    assert covariance[0] == pytest.approx(0.0025 / 0.25) and covariance[35] == pytest.approx(
        0.0025 / 0.25)
    reset = odometry(2.0, 3.0, 3.0, 0.0, 0.0)  # a new run: no motion to tell
    assert "twist" not in with_twist(reset, after)
