"""`zccm mcap export --ros2 | --rosbag2`: a recording rewritten in standard ROS 2 types.

Each message is read as replay reads it (back to the bytes that travelled), decoded with its
type and written in the CDR encoding of the ROS 2 type the message maps itself to
(``to_ros2``, zccm/model/ros2.py), under ROS 2's own names (``pkg/msg/Type``): the thesis's
images, true poses and odometry as sensor_msgs, geometry_msgs and nav_msgs, the camera's
calibration as sensor_msgs/msg/CameraInfo, the detector's discs as
visualization_msgs/msg/ImageMarker, the deployment clock's ticks as rosgraph_msgs/msg/Clock
on /clock (so playback with use_sim_time follows them), the components' logs as
rcl_interfaces/msg/Log on /rosout, and every other message as std_msgs/msg/String holding
its JSON. What ROS 2 tools expect beside them is derived: the frames on /tf (odom ->
base_link from the odometry, world -> camera from the calibration) and /tf_static (world ->
odom: the odometry starts where the exploration does, in the world frame), and each
Odometry's twist, from the change of its pose over its step, with the covariance of that
change. Header stamps are the messages' own (the deployment clock); the MCAP log and
publish times are kept. Topic names are the keys with the characters ROS 2 refuses replaced
by _. Admin events (states, progress) are left out and counted.

``--rosbag2 DIR`` writes the folder `ros2 bag` reads: DIR/DIR_0.mcap and its metadata.yaml.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml
from mcap.writer import Writer
from mcap_ros2._dynamic import serialize_dynamic

from zccm.data.replay import Player
from zccm.errors import DecodeError, UsageError
from zccm.files import written
from zccm.model import ros2
from zccm.model.message import Message, message_type, split_encoding
from zccm.model.ros2 import DEFINITIONS, full_name
from zccm.wire import keys
from zccm.wire.protocol import AdminEvent

SEPARATOR = "=" * 80
STRING = "std_msgs/msg/String"
ODOMETRY = "nav_msgs/msg/Odometry"
FIXED_TOPICS = {"rosgraph_msgs/msg/Clock": "/clock", "rcl_interfaces/msg/Log": "/rosout"}
Progress = Callable[[float, int], None]
SKIPPED = "skipped: did not decode as their type"
LEFT_OUT = "left out: admin events (states, progress)"
_FOREVER = "    sec: 2147483647\n    nsec: 4294967295"


def qos(*, latched: bool = False) -> str:
    """The offered QoS of a topic as rosbag2 writes it: reliable, volatile (transient local
    and kept last for /tf_static, so a late subscriber still gets the static frames)."""
    history, depth, durability = (1, 1, 1) if latched else (3, 0, 2)
    return (f"- history: {history}\n  depth: {depth}\n  reliability: 1\n"
            f"  durability: {durability}\n  deadline:\n{_FOREVER}\n  lifespan:\n{_FOREVER}\n"
            f"  liveliness: 1\n  liveliness_lease_duration:\n{_FOREVER}\n"
            "  avoid_ros_namespace_conventions: false")


def msgdef(datatype: str) -> str:
    """The definition of ``datatype`` followed by those it uses, in the ros2msg layout."""
    order: list[str] = []

    def visit(name: str) -> None:
        for line in DEFINITIONS[name].splitlines():
            used = line.split()[0].split("[")[0]
            if "/" in used and full_name(used) not in order:
                order.append(full_name(used))
                visit(full_name(used))

    visit(datatype)
    return "\n".join([DEFINITIONS[datatype], *(
        f"{SEPARATOR}\nMSG: {n.replace('/msg/', '/')}\n{DEFINITIONS[n]}" for n in order)])


def ros2_form(message: Message) -> tuple[str, dict[str, Any]]:
    """The message's own ROS 2 shape, or its JSON as std_msgs/msg/String (a raw blob field
    left out)."""
    if hasattr(message, "to_ros2"):
        shaped: tuple[str, dict[str, Any]] = message.to_ros2()
        return shaped
    blob = type(message).__blob_field__
    return STRING, {"data": message.model_dump_json(exclude={blob} if blob else None)}


def ros2_topic(key: str, datatype: str) -> str:
    """The key as a ROS 2 name; the deployment clock is /clock (for use_sim_time) and the
    logs are /rosout."""
    if datatype in FIXED_TOPICS:
        return FIXED_TOPICS[datatype]
    return "/" + re.sub(r"[^A-Za-z0-9_/]", "_", keys.without_root(key))


def with_twist(current: dict[str, Any], previous: dict[str, Any] | None) -> dict[str, Any]:
    """An Odometry with the twist of the step since ``previous`` on its topic: the change
    of pose as an arc, in the robot's frame, over the time between the two stamps; its
    covariance is that of the change (the growth of the pose covariance, turned into the
    robot's frame) over the step squared."""
    if previous is None:
        return current
    dt = _seconds(current["header"]["stamp"]) - _seconds(previous["header"]["stamp"])
    if dt <= 0:
        return current
    (x0, y0, yaw0), (x1, y1, yaw1) = _planar(previous), _planar(current)
    turned = math.atan2(math.sin(yaw1 - yaw0), math.cos(yaw1 - yaw0))
    # the step as an arc: its chord points along the mid heading, and is shorter than
    # the arc by sin(a/2)/(a/2) for a turn a
    middle = yaw0 + turned / 2
    cos, sin = math.cos(middle), math.sin(middle)
    arc = 1.0 if abs(turned) < 1e-9 else (turned / 2) / math.sin(turned / 2)
    dx, dy = (x1 - x0) * arc, (y1 - y0) * arc
    grown = (np.array(current["pose"]["covariance"]) -
             np.array(previous["pose"]["covariance"])).reshape(6, 6)
    if np.trace(grown) < 0:  # the estimate was reset (a new run): no motion to tell
        return current
    rotation = np.eye(6)
    rotation[:2, :2] = [[cos, sin], [-sin, cos]]  # world -> the robot's frame
    twist_covariance = rotation @ grown @ rotation.T / dt ** 2
    twist_covariance = (twist_covariance + twist_covariance.T) / 2
    np.fill_diagonal(twist_covariance, np.maximum(np.diag(twist_covariance), 0.0))
    return {**current, "twist": {
        "twist": {"linear": {"x": (cos * dx + sin * dy) / dt, "y": (cos * dy - sin * dx) / dt,
                             "z": 0.0},
                  "angular": {"x": 0.0, "y": 0.0, "z": turned / dt}},
        "covariance": twist_covariance.ravel().tolist()}}


def _seconds(stamp: dict[str, int]) -> float:
    return stamp["sec"] + stamp["nanosec"] / 1e9


def _planar(odometry: dict[str, Any]) -> tuple[float, float, float]:
    pose = odometry["pose"]["pose"]
    q = pose["orientation"]
    return pose["position"]["x"], pose["position"]["y"], 2 * math.atan2(q["z"], q["w"])


@dataclass
class Topic:
    name: str
    datatype: str
    channel: int
    count: int = 0
    latched: bool = False


@dataclass
class Ros2Writer:
    """An MCAP file in the ros2 profile, a channel per topic with rosbag2's metadata."""

    stream: IO[bytes]
    writer: Writer = field(init=False)
    schemas: dict[str, int] = field(default_factory=dict)
    encoders: dict[str, Any] = field(default_factory=dict)
    topics: dict[str, Topic] = field(default_factory=dict)
    first_ns: int | None = None
    last_ns: int = 0

    def __post_init__(self) -> None:
        self.writer = Writer(self.stream)
        self.writer.start(profile="ros2", library="zccm")

    def write(self, topic: str, datatype: str, message: dict[str, Any], log_ns: int,
              publish_ns: int, *, sequence: int = 0) -> None:
        if datatype not in self.schemas:
            text = msgdef(datatype)
            self.schemas[datatype] = self.writer.register_schema(
                name=datatype, encoding="ros2msg", data=text.encode())
            self.encoders[datatype] = serialize_dynamic(datatype, text)[datatype]
        found = self.topics.get(topic)
        if found is None:
            latched = topic == "/tf_static"
            channel = self.writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self.schemas[datatype],
                metadata={"offered_qos_profiles": qos(latched=latched)})
            found = self.topics[topic] = Topic(topic, datatype, channel, latched=latched)
        self.writer.add_message(channel_id=found.channel, log_time=log_ns,
                                publish_time=publish_ns, sequence=sequence,
                                data=self.encoders[datatype](message))
        found.count += 1
        self.first_ns = log_ns if self.first_ns is None else min(self.first_ns, log_ns)
        self.last_ns = max(self.last_ns, log_ns)

    def finish(self) -> None:
        self.writer.finish()


def shaped_messages(source: Path, counts: dict[str, int], *, start: float | None = None,
                    end: float | None = None
                    ) -> Iterator[tuple[str, str, dict[str, Any], Any]]:
    """(topic, ROS 2 type, fields, the sample) for every message of the recording and what
    is derived beside it; what is skipped or left out is counted in ``counts``."""
    reader = Player(None, source, rate=0.0, clock=True, admin=True, start=start, end=end)
    last_odometry: dict[str, dict[str, Any]] = {}
    static_sent = False
    for sample in reader.samples():
        cls = message_type(split_encoding(sample.encoding)[1])
        if cls is None:  # a type this host cannot import: the JSON as it travelled
            yield (ros2_topic(sample.key, STRING), STRING,
                   {"data": sample.payload.decode("utf-8", "replace")}, sample)
            continue
        try:
            decoded = cls.decode(sample.payload, sample.attachment_header)
        except DecodeError:  # a damaged file: counted, and the rest goes on
            counts[SKIPPED] = counts.get(SKIPPED, 0) + 1
            continue
        if isinstance(decoded, AdminEvent):
            counts[LEFT_OUT] = counts.get(LEFT_OUT, 0) + 1
            continue
        datatype, message = ros2_form(decoded)
        topic = ros2_topic(sample.key, datatype)
        if datatype == ODOMETRY:
            message = with_twist(message, last_odometry.get(topic))
            last_odometry[topic] = message
            if not static_sent:  # the odometry's frame in the world, once
                static_sent = True
                yield "/tf_static", "tf2_msgs/msg/TFMessage", {"transforms": [
                    ros2.planar_transform(0.0, "world", message["header"]["frame_id"],
                                          0.0, 0.0, 0.0)]}, sample
        yield topic, datatype, message, sample
        if hasattr(decoded, "ros2_extras"):
            for extra_topic, extra_type, extra in decoded.ros2_extras():
                yield extra_topic or topic, extra_type, extra, sample


def export(source: Path, target: Path, *, start: float | None = None,
           end: float | None = None, progress: Progress | None = None) -> dict[str, int]:
    """Write ``target``; the count of messages per ROS 2 type written (and of those
    skipped or left out). ``start``, ``end``: seconds into the recording, as replay's;
    ``progress``: told (seconds into the recording, messages written) as it goes."""
    counts: dict[str, int] = {}
    with written(target) as stream:
        _write(source, stream, counts, start=start, end=end, progress=progress)
    return counts


def export_rosbag2(source: Path, folder: Path, *, start: float | None = None,
                   end: float | None = None, progress: Progress | None = None
                   ) -> dict[str, int]:
    """Write the rosbag2 folder ``folder`` (refused if it exists, as `ros2 bag record -o`
    refuses): its .mcap and the metadata.yaml that `ros2 bag info` reads."""
    if folder.exists():
        raise UsageError(f"--rosbag2 {folder}: exists; a rosbag2 folder is written new")
    if not folder.parent.is_dir():
        raise UsageError(f"--rosbag2 {folder}: no folder {folder.parent} to write it in")
    counts: dict[str, int] = {}
    folder.mkdir()
    name = f"{folder.name}_0.mcap"
    with written(folder / name) as stream:
        bag = _write(source, stream, counts, start=start, end=end, progress=progress)
    (folder / "metadata.yaml").write_text(yaml.safe_dump(metadata(bag, name), sort_keys=False))
    return counts


def _write(source: Path, stream: IO[bytes], counts: dict[str, int], *,
           start: float | None, end: float | None, progress: Progress | None) -> Ros2Writer:
    bag = Ros2Writer(stream)
    first: int | None = None
    for number, (topic, datatype, message, sample) in enumerate(
            shaped_messages(source, counts, start=start, end=end)):
        bag.write(topic, datatype, message, sample.log_ns, sample.publish_ns,
                  sequence=sample.sequence)
        counts[datatype] = counts.get(datatype, 0) + 1
        first = sample.log_ns if first is None else first
        if progress is not None and number % 500 == 0:
            progress((sample.log_ns - first) / 1e9 + (start or 0.0), number + 1)
    bag.finish()
    return bag


def metadata(bag: Ros2Writer, name: str) -> dict[str, Any]:
    """rosbag2's metadata.yaml (version 5, as Humble writes it) for one .mcap file."""
    start = bag.first_ns or 0
    duration = bag.last_ns - start if bag.first_ns is not None else 0
    total = sum(t.count for t in bag.topics.values())
    return {"rosbag2_bagfile_information": {
        "version": 5, "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.datatype,
                                "serialization_format": "cdr",
                                "offered_qos_profiles": qos(latched=t.latched)},
             "message_count": t.count} for t in bag.topics.values()],
        "compression_format": "", "compression_mode": "",
        "relative_file_paths": [name],
        "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total}]}}
