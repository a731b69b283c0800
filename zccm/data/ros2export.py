"""`zccm mcap export --ros2`: a recording rewritten in standard ROS 2 types, for rosbag2.

Each message is read as replay reads it (back to the bytes that travelled), decoded with its
type and written with mcap-ros2-support in the CDR encoding of a ROS 2 type: images as
sensor_msgs/msg/CompressedImage or Image, true poses as geometry_msgs/msg/PoseStamped
(frame ``world``), odometry as nav_msgs/msg/Odometry (``odom`` -> ``base_link``, the 3x3
covariance over x, y, yaw placed in the 6x6), and every other message as std_msgs/msg/String
holding its JSON; the deployment clock's ticks go to /clock as rosgraph_msgs/msg/Clock, so
`ros2 bag play --clock`-less playback with use_sim_time follows them. Header stamps are the
messages' own (the deployment clock); the MCAP log and publish times are kept. Topic names
are the keys with the characters ROS 2 refuses replaced by _. Admin events are not exported.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mcap_ros2.writer import Writer

from zccm.data.replay import Player
from zccm.model.message import message_type, split_encoding
from zccm.wire.protocol import ClockTick  # noqa: F401  (registers the clock tick type)

HEADER = "std_msgs/Header header"
DEFINITIONS = {  # ROS 2's own message definitions, as rosbag2 stores them
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/String": "string data",
    "rosgraph_msgs/Clock": "builtin_interfaces/Time clock",
    "sensor_msgs/CompressedImage": f"{HEADER}\nstring format\nuint8[] data",
    "sensor_msgs/Image": f"{HEADER}\nuint32 height\nuint32 width\nstring encoding\n"
                         "uint8 is_bigendian\nuint32 step\nuint8[] data",
    "geometry_msgs/PoseStamped": f"{HEADER}\ngeometry_msgs/Pose pose",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular",
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance",
    "nav_msgs/Odometry": f"{HEADER}\nstring child_frame_id\n"
                         "geometry_msgs/PoseWithCovariance pose\n"
                         "geometry_msgs/TwistWithCovariance twist",
}
SEPARATOR = "=" * 80


def msgdef(datatype: str) -> str:
    """The definition of ``datatype`` followed by those it uses, in the ros2msg layout."""
    order: list[str] = []

    def visit(name: str) -> None:
        for line in DEFINITIONS[name].splitlines():
            used = line.split()[0].split("[")[0]
            if "/" in used and used not in order:
                order.append(used)
                visit(used)

    visit(datatype)
    return "\n".join([DEFINITIONS[datatype], *(f"{SEPARATOR}\nMSG: {n}\n{DEFINITIONS[n]}"
                                               for n in order)])


def stamp(seconds: float) -> dict[str, int]:
    nanoseconds = max(0, round(seconds * 1e9))
    return {"sec": nanoseconds // 1_000_000_000, "nanosec": nanoseconds % 1_000_000_000}


def pose(x: float, y: float, theta: float) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2),
                            "w": math.cos(theta / 2)}}


def image(m: Any) -> tuple[str, dict[str, Any]]:
    header = {"stamp": stamp(m.stamp), "frame_id": m.frame_id}
    if m.format == "jpeg":
        return "sensor_msgs/CompressedImage", {"header": header, "format": "jpeg",
                                               "data": m.data}
    return "sensor_msgs/Image", {"header": header, "height": m.height, "width": m.width,
                                 "encoding": m.format, "is_bigendian": 0,
                                 "step": m.width * 3, "data": m.data}


def true_pose(m: Any) -> tuple[str, dict[str, Any]]:
    return "geometry_msgs/PoseStamped", {"header": {"stamp": stamp(m.stamp),
                                                    "frame_id": "world"},
                                         "pose": pose(m.x, m.y, m.theta)}


def odometry(m: Any) -> tuple[str, dict[str, Any]]:
    covariance = [0.0] * 36
    for i, row in enumerate((0, 1, 5)):  # x, y, yaw of the 6x6 (x, y, z, roll, pitch, yaw)
        for j, column in enumerate((0, 1, 5)):
            covariance[6 * row + column] = m.covariance[3 * i + j]
    zero = {"x": 0.0, "y": 0.0, "z": 0.0}
    return "nav_msgs/Odometry", {
        "header": {"stamp": stamp(m.stamp), "frame_id": "odom"}, "child_frame_id": "base_link",
        "pose": {"pose": pose(m.x, m.y, m.theta), "covariance": covariance},
        "twist": {"twist": {"linear": zero, "angular": zero}, "covariance": [0.0] * 36}}


def clock(m: Any) -> tuple[str, dict[str, Any]]:
    return "rosgraph_msgs/Clock", {"clock": stamp(m.t)}


CONVERSIONS: dict[str, Callable[[Any], tuple[str, dict[str, Any]]]] = {
    "vision.Image": image, "thesis.Pose2D": true_pose, "thesis.OdometryEstimate": odometry,
    "zccm.ClockTick": clock}


def ros2_topic(key: str, datatype: str) -> str:
    """The key as a ROS 2 name; the deployment clock is /clock, for use_sim_time."""
    if datatype == "rosgraph_msgs/Clock":
        return "/clock"
    return "/" + re.sub(r"[^A-Za-z0-9_/]", "_", key.removeprefix("zccm/"))


def export(source: Path, target: Path) -> dict[str, int]:
    """Write ``target``; the count of messages per ROS 2 type written."""
    reader = Player(None, source, rate=0.0, clock=True)
    counts: dict[str, int] = {}
    schemas: dict[str, Any] = {}
    with target.open("wb") as stream:
        writer = Writer(stream)
        for sample in reader.samples():
            cls = message_type(split_encoding(sample.encoding)[1])
            convert = CONVERSIONS.get(cls.type_name()) if cls is not None else None
            if cls is not None and convert is not None:
                datatype, message = convert(cls.decode(sample.payload, sample.attachment_header))
            elif cls is not None:  # its JSON; a raw blob field is left out
                blob = cls.__blob_field__
                decoded = cls.decode(sample.payload, sample.attachment_header)
                text = decoded.model_dump_json(exclude={blob} if blob else None)
                datatype, message = "std_msgs/String", {"data": text}
            else:  # a type this host cannot import: the JSON as it travelled
                datatype = "std_msgs/String"
                message = {"data": sample.payload.decode("utf-8", "replace")}
            if datatype not in schemas:
                schemas[datatype] = writer.register_msgdef(datatype, msgdef(datatype))
            writer.write_message(ros2_topic(sample.key, datatype), schemas[datatype], message,
                                 log_time=sample.log_ns, publish_time=sample.publish_ns,
                                 sequence=sample.sequence)
            counts[datatype] = counts.get(datatype, 0) + 1
        writer.finish()
    return counts
