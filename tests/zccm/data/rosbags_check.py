"""zccm's ROS 2 exports read by rosbags, the pure-Python rosbag library ROS 2 users have."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from rosbags.rosbag1 import Reader as Rosbag1Reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

HUMBLE = get_typestore(Stores.ROS2_HUMBLE)


def read_rosbag2(folder: Path) -> tuple[dict[str, int], dict[str, list[object]]]:
    """The messages per topic, deserialized by ROS 2 Humble's own definitions (which the
    bag's must equal, field for field); the first three of each topic kept to look at."""
    counts: dict[str, int] = {}
    kept: dict[str, list[object]] = {}
    with Reader(folder) as reader:
        for connection in reader.connections:
            for name, (_, fields) in get_types_from_msg(connection.msgdef.data,
                                                        connection.msgtype).items():
                assert str(fields) == str(HUMBLE.fielddefs[name][1]), name
        for connection, _, raw in reader.messages():
            message = HUMBLE.deserialize_cdr(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if len(kept.setdefault(connection.topic, [])) < 3:
                kept[connection.topic].append(message)
        assert sum(counts.values()) == reader.message_count
    return counts, kept


def converted_count(source: Path, target: Path) -> int:
    """`rosbags-convert` of an export to a ROS 1 bag, as a user would run it; the
    messages the ROS 1 bag holds."""
    converter = Path(sys.executable).with_name("rosbags-convert")
    done = subprocess.run([str(converter), "--src", str(source), "--dst", str(target)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    with Rosbag1Reader(target) as reader:
        return sum(1 for _ in reader.messages())
