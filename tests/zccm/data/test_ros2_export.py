"""`zccm mcap export --ros2`, read back with the mcap ROS 2 decoder a rosbag2 user has."""

from __future__ import annotations

import math
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tests.conftest import ROOT, Processes
from zccm.data.ros2export import msgdef

OLD = ROOT / "tests" / "data" / "recorded_v0_1.mcap"  # a camera run of release 0.1


def test_a_camera_run_exports_to_standard_ros2_types(procs: Processes, tmp_path: Path) -> None:
    out = tmp_path / "ros2.mcap"
    result = procs.run("mcap", "export", "--ros2", str(OLD), str(out))
    assert result.returncode == 0, result.stderr
    assert "17 sensor_msgs/CompressedImage" in result.stdout
    with out.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        first: dict[str, object] = {}
        counts: dict[str, int] = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert message.log_time > 0
            counts[schema.name] = counts.get(schema.name, 0) + 1
            first.setdefault(channel.topic, decoded)
    assert counts["geometry_msgs/PoseStamped"] == 600 and counts["nav_msgs/Odometry"] == 599
    assert counts["rosgraph_msgs/Clock"] > 0
    image = first["/thesis_camera/camera/image"]
    assert image.format == "jpeg" and bytes(image.data[:2]) == b"\xff\xd8"
    assert image.header.frame_id == "camera"
    pose = first["/thesis_camera/pioneer/pose"]
    assert pose.header.frame_id == "world"
    assert math.isclose(pose.pose.orientation.w ** 2 + pose.pose.orientation.z ** 2, 1.0)
    odometry = first["/thesis_camera/odometry/estimate"]
    assert odometry.child_frame_id == "base_link" and len(odometry.pose.covariance) == 36
    observation = first["/thesis_camera/detector/observation"]
    assert '"source":"camera"' in observation.data  # the rest as std_msgs/String JSON


def test_export_needs_its_format(procs: Processes, tmp_path: Path) -> None:
    result = procs.run("mcap", "export", str(OLD), str(tmp_path / "x.mcap"))
    assert result.returncode == 2 and "needs --ros2" in result.stderr


def test_definitions_carry_what_they_use() -> None:
    text = msgdef("nav_msgs/Odometry")
    for used in ("std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose",
                 "geometry_msgs/Twist", "geometry_msgs/Vector3"):
        assert f"MSG: {used}\n" in text
    assert text.count("MSG: geometry_msgs/Pose\n") == 1
