"""ROS 2's standard message shapes, for the types that have one: what `zccm mcap export
--ros2` writes (zccm/data/ros2export.py).

A message type maps itself with ``to_ros2()``, returning a ROS 2 type name (one of
``DEFINITIONS``) and its fields, as it maps itself onto Foxglove's shapes with
``to_foxglove()``; a type without one is exported as std_msgs/String holding its JSON.
"""

from __future__ import annotations

import math
from typing import Any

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


def stamp(seconds: float) -> dict[str, int]:
    """builtin_interfaces/Time of a stamp on the deployment clock."""
    nanoseconds = max(0, round(seconds * 1e9))
    return {"sec": nanoseconds // 1_000_000_000, "nanosec": nanoseconds % 1_000_000_000}


def header(seconds: float, frame_id: str) -> dict[str, Any]:
    return {"stamp": stamp(seconds), "frame_id": frame_id}


def planar_pose(x: float, y: float, theta: float) -> dict[str, Any]:
    """geometry_msgs/Pose of a pose in the plane (heading ``theta`` about z)."""
    return {"position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2),
                            "w": math.cos(theta / 2)}}


def planar_covariance(covariance: list[float]) -> list[float]:
    """A 3x3 covariance over (x, y, yaw), row major, placed in ROS's 6x6 over (x, y, z,
    roll, pitch, yaw)."""
    full = [0.0] * 36
    for i, row in enumerate((0, 1, 5)):
        for j, column in enumerate((0, 1, 5)):
            full[6 * row + column] = covariance[3 * i + j]
    return full
