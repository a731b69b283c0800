"""Foxglove's well-known message shapes, in JSON, for the types that have one.

A message class opts in with two methods, ``to_foxglove() -> (schema name, dict)`` (a name
below) and the class method ``from_foxglove(dict)``; the recorder then writes its channel in
that shape, so Foxglove's Image and 3D panels show it with no plugin, and replay turns it back
into the class. The schemas are Foxglove's JSON Schemas (bytes as base64 strings).
"""

from __future__ import annotations

import base64
import math
from typing import Any

TIME = {"type": "object", "title": "time",
        "properties": {"sec": {"type": "integer", "minimum": 0},
                       "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
VECTOR = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
QUATERNION = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
BYTES = {"type": "string", "contentEncoding": "base64"}

SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.CompressedImage": {
        "title": "foxglove.CompressedImage", "type": "object",
        "properties": {"timestamp": TIME, "frame_id": {"type": "string"}, "data": BYTES,
                       "format": {"type": "string"}},
        "required": ["timestamp", "frame_id", "data", "format"]},
    "foxglove.RawImage": {
        "title": "foxglove.RawImage", "type": "object",
        "properties": {"timestamp": TIME, "frame_id": {"type": "string"},
                       "width": {"type": "integer", "minimum": 0},
                       "height": {"type": "integer", "minimum": 0},
                       "encoding": {"type": "string"}, "step": {"type": "integer", "minimum": 0},
                       "data": BYTES},
        "required": ["timestamp", "frame_id", "width", "height", "encoding", "step", "data"]},
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame", "type": "object",
        "properties": {"timestamp": TIME, "frame_id": {"type": "string"},
                       "pose": {"type": "object",
                                "properties": {"position": VECTOR, "orientation": QUATERNION},
                                "required": ["position", "orientation"]}},
        "required": ["timestamp", "frame_id", "pose"]},
}


def timestamp(seconds: float) -> dict[str, int]:
    """Foxglove's {sec, nsec} for a time in seconds (the deployment clock's, here)."""
    nanoseconds = max(0, round(seconds * 1e9))
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


def seconds(stamp: dict[str, int]) -> float:
    return stamp["sec"] + stamp["nsec"] * 1e-9


def exact_stamp(seconds: float) -> dict[str, float]:
    """The stamp as the float it was, beside Foxglove's {sec, nsec}, which rounds it to a
    nanosecond: replay gives back the very message (Foxglove ignores the extra field)."""
    return {"zccm_stamp": seconds}


def stamp_of(shape: dict[str, Any]) -> float:
    if "zccm_stamp" in shape:
        return float(shape["zccm_stamp"])
    return seconds(shape["timestamp"])


def encode_bytes(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def decode_bytes(text: str) -> bytes:
    return base64.b64decode(text, validate=True)


def planar_pose(x: float, y: float, theta: float) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2),
                            "w": math.cos(theta / 2)}}


def heading(orientation: dict[str, float]) -> float:
    """The yaw of a quaternion about z."""
    return 2 * math.atan2(orientation["z"], orientation["w"])
