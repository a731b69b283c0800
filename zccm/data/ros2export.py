"""`zccm mcap export --ros2`: a recording rewritten in standard ROS 2 types, for rosbag2.

Each message is read as replay reads it (back to the bytes that travelled), decoded with its
type and written with mcap-ros2-support in the CDR encoding of the ROS 2 type the message
maps itself to (``to_ros2``, zccm/model/ros2.py): the thesis's images, true poses and
odometry as sensor_msgs, geometry_msgs and nav_msgs, the deployment clock's ticks as
rosgraph_msgs/msg/Clock on /clock (so playback with use_sim_time follows them), and every
other message as std_msgs/msg/String holding its JSON. Header stamps are the messages' own
(the deployment clock); the MCAP log and publish times are kept. Topic names are the keys
with the characters ROS 2 refuses replaced by _. Admin events are not exported.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from mcap_ros2.writer import Writer

from zccm.data.replay import Player
from zccm.errors import DecodeError
from zccm.files import written
from zccm.model.message import Message, message_type, split_encoding
from zccm.model.ros2 import DEFINITIONS
from zccm.wire import keys
from zccm.wire.protocol import ClockTick  # noqa: F401  (registers the clock tick type)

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


def ros2_form(message: Message) -> tuple[str, dict[str, Any]]:
    """The message's own ROS 2 shape, or its JSON as std_msgs/String (a raw blob field
    left out)."""
    if hasattr(message, "to_ros2"):
        shaped: tuple[str, dict[str, Any]] = message.to_ros2()
        return shaped
    blob = type(message).__blob_field__
    return "std_msgs/String", {"data": message.model_dump_json(exclude={blob} if blob else None)}


def ros2_topic(key: str, datatype: str) -> str:
    """The key as a ROS 2 name; the deployment clock is /clock, for use_sim_time."""
    if datatype == "rosgraph_msgs/Clock":
        return "/clock"
    return "/" + re.sub(r"[^A-Za-z0-9_/]", "_", keys.without_root(key))


SKIPPED = "skipped: did not decode as their type"


def export(source: Path, target: Path) -> dict[str, int]:
    """Write ``target``; the count of messages per ROS 2 type written (and ``SKIPPED``)."""
    reader = Player(None, source, rate=0.0, clock=True)
    counts: dict[str, int] = {}
    schemas: dict[str, Any] = {}
    with written(target) as stream:
        writer = Writer(stream)
        for sample in reader.samples():
            cls = message_type(split_encoding(sample.encoding)[1])
            if cls is not None:
                try:
                    decoded = cls.decode(sample.payload, sample.attachment_header)
                except DecodeError:  # a damaged file: counted, and the rest goes on
                    counts[SKIPPED] = counts.get(SKIPPED, 0) + 1
                    continue
                datatype, message = ros2_form(decoded)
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
