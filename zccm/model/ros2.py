"""ROS 2's standard message shapes, for the types that have one: what `zccm mcap export
--ros2` writes (zccm/data/ros2export.py).

A message type maps itself with ``to_ros2()``, returning a ROS 2 type name (one of
``DEFINITIONS``, ``pkg/msg/Type`` as ROS 2 names them) and its fields, as it maps itself onto
Foxglove's shapes with ``to_foxglove()``; ``ros2_extras()`` adds what ROS 2 tools expect
beside it on topics of their own (the frames on /tf). A type without ``to_ros2`` is exported
as std_msgs/msg/String holding its JSON.
"""

from __future__ import annotations

import math
from typing import Any

HEADER = "std_msgs/Header header"
POINT = "float64 x\nfloat64 y\nfloat64 z"
COLOR = "float32 r\nfloat32 g\nfloat32 b\nfloat32 a"
DEFINITIONS = {  # ROS 2's own message definitions (Humble and later), as rosbag2 stores them
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec",
    "builtin_interfaces/msg/Duration": "int32 sec\nuint32 nanosec",
    "std_msgs/msg/String": "string data",
    "std_msgs/msg/ColorRGBA": COLOR,
    "rosgraph_msgs/msg/Clock": "builtin_interfaces/Time clock",
    "sensor_msgs/msg/CompressedImage": f"{HEADER}\nstring format\nuint8[] data",
    "sensor_msgs/msg/Image": f"{HEADER}\nuint32 height\nuint32 width\nstring encoding\n"
                             "uint8 is_bigendian\nuint32 step\nuint8[] data",
    "sensor_msgs/msg/CameraInfo": f"{HEADER}\nuint32 height\nuint32 width\n"
                                  "string distortion_model\nfloat64[] d\nfloat64[9] k\n"
                                  "float64[9] r\nfloat64[12] p\nuint32 binning_x\n"
                                  "uint32 binning_y\nsensor_msgs/RegionOfInterest roi",
    "sensor_msgs/msg/RegionOfInterest": "uint32 x_offset\nuint32 y_offset\nuint32 height\n"
                                        "uint32 width\nbool do_rectify",
    "geometry_msgs/msg/PoseStamped": f"{HEADER}\ngeometry_msgs/Pose pose",
    "geometry_msgs/msg/Pose": "geometry_msgs/Point position\n"
                              "geometry_msgs/Quaternion orientation",
    "geometry_msgs/msg/Point": POINT,
    "geometry_msgs/msg/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/msg/Vector3": POINT,
    "geometry_msgs/msg/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular",
    "geometry_msgs/msg/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance",
    "geometry_msgs/msg/TwistWithCovariance": "geometry_msgs/Twist twist\n"
                                             "float64[36] covariance",
    "geometry_msgs/msg/Transform": "geometry_msgs/Vector3 translation\n"
                                   "geometry_msgs/Quaternion rotation",
    "geometry_msgs/msg/TransformStamped": f"{HEADER}\nstring child_frame_id\n"
                                          "geometry_msgs/Transform transform",
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms",
    "nav_msgs/msg/Odometry": f"{HEADER}\nstring child_frame_id\n"
                             "geometry_msgs/PoseWithCovariance pose\n"
                             "geometry_msgs/TwistWithCovariance twist",
    "rcl_interfaces/msg/Log": "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\n"
                              "byte FATAL=50\nbuiltin_interfaces/Time stamp\nuint8 level\n"
                              "string name\nstring msg\nstring file\nstring function\n"
                              "uint32 line",
    "visualization_msgs/msg/ImageMarker": "int32 CIRCLE=0\nint32 LINE_STRIP=1\n"
                                          "int32 LINE_LIST=2\nint32 POLYGON=3\n"
                                          "int32 POINTS=4\nint32 ADD=0\nint32 REMOVE=1\n"
                                          f"{HEADER}\nstring ns\nint32 id\nint32 type\n"
                                          "int32 action\ngeometry_msgs/Point position\n"
                                          "float32 scale\nstd_msgs/ColorRGBA outline_color\n"
                                          "uint8 filled\nstd_msgs/ColorRGBA fill_color\n"
                                          "builtin_interfaces/Duration lifetime\n"
                                          "geometry_msgs/Point[] points\n"
                                          "std_msgs/ColorRGBA[] outline_colors",
}
LOG_LEVELS = {"DEBUG": 10, "INFO": 20, "WARNING": 30, "ERROR": 40, "CRITICAL": 50}


def full_name(used: str) -> str:
    """A type as a definition names it (``pkg/Type``) as its key here (``pkg/msg/Type``)."""
    package, _, name = used.partition("/")
    return used if "/msg/" in used else f"{package}/msg/{name}"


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


def transform(seconds: float, parent: str, child: str, translation: tuple[float, float, float],
              rotation: tuple[float, float, float, float]) -> dict[str, Any]:
    """geometry_msgs/TransformStamped from ``parent`` to ``child``."""
    x, y, z = translation
    qx, qy, qz, qw = rotation
    return {"header": header(seconds, parent), "child_frame_id": child,
            "transform": {"translation": {"x": x, "y": y, "z": z},
                          "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}}}


def planar_transform(seconds: float, parent: str, child: str, x: float, y: float,
                     theta: float) -> dict[str, Any]:
    return transform(seconds, parent, child, (x, y, 0.0),
                     (0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)))
