"""Foxglove's well-known message shapes, in JSON, for the types that have one.

A message class opts in with two methods, ``to_foxglove() -> (schema name, dict)`` (a name
below) and the class method ``from_foxglove(dict)``; the recorder then writes its channel in
that shape, so Foxglove's Image and 3D panels show it with no plugin, and replay turns it back
into the class. The schemas are Foxglove's JSON Schemas (bytes as base64 strings).
"""

from __future__ import annotations

import base64
import json
import math
from typing import Any

TIME = {"type": "object", "title": "time",
        "properties": {"sec": {"type": "integer", "minimum": 0},
                       "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
VECTOR = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
QUATERNION = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
BYTES = {"type": "string", "contentEncoding": "base64"}
POINT2 = {"type": "object", "properties": {k: {"type": "number"} for k in "xy"}}
COLOR = {"type": "object", "properties": {k: {"type": "number", "minimum": 0, "maximum": 1}
                                          for k in "rgba"}}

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
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform", "type": "object",
        "properties": {"timestamp": TIME, "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": VECTOR,
                       "rotation": QUATERNION},
        "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation",
                     "rotation"]},
    "foxglove.CameraCalibration": {
        "title": "foxglove.CameraCalibration", "type": "object",
        "properties": {"timestamp": TIME, "frame_id": {"type": "string"},
                       "width": {"type": "integer", "minimum": 0},
                       "height": {"type": "integer", "minimum": 0},
                       "distortion_model": {"type": "string"},
                       "D": {"type": "array", "items": {"type": "number"}},
                       "K": {"type": "array", "items": {"type": "number"}},
                       "R": {"type": "array", "items": {"type": "number"}},
                       "P": {"type": "array", "items": {"type": "number"}}},
        "required": ["timestamp", "frame_id", "width", "height", "distortion_model", "D", "K",
                     "R", "P"]},
    "foxglove.ImageAnnotations": {
        "title": "foxglove.ImageAnnotations", "type": "object",
        "properties": {
            "circles": {"type": "array", "items": {
                "type": "object", "properties": {
                    "timestamp": TIME, "position": POINT2, "diameter": {"type": "number"},
                    "thickness": {"type": "number"}, "fill_color": COLOR,
                    "outline_color": COLOR}}},
            "points": {"type": "array", "items": {
                "type": "object", "properties": {
                    "timestamp": TIME,
                    "type": {"type": "integer", "description": "0 unknown, 1 points, 2 line"
                             " loop, 3 line strip, 4 line list"},
                    "points": {"type": "array", "items": POINT2},
                    "outline_color": COLOR, "outline_colors": {"type": "array", "items": COLOR},
                    "fill_color": COLOR, "thickness": {"type": "number"}}}},
            "texts": {"type": "array", "items": {
                "type": "object", "properties": {
                    "timestamp": TIME, "position": POINT2, "text": {"type": "string"},
                    "font_size": {"type": "number"}, "text_color": COLOR,
                    "background_color": COLOR}}}},
        "required": ["circles", "points", "texts"]},
    "foxglove.Log": {
        "title": "foxglove.Log", "type": "object",
        "properties": {"timestamp": TIME,
                       "level": {"type": "integer", "minimum": 0, "maximum": 5,
                                 "description": "0 unknown, 1 debug, 2 info, 3 warning, "
                                                "4 error, 5 fatal"},
                       "message": {"type": "string"}, "name": {"type": "string"},
                       "file": {"type": "string"},
                       "line": {"type": "integer", "minimum": 0}},
        "required": ["timestamp", "level", "message", "name", "file", "line"]},
}
LOG_LEVELS = {"DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "CRITICAL": 5}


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


def frame_transform(seconds: float, parent: str, child: str, x: float, y: float,
                    theta: float) -> dict[str, Any]:
    """foxglove.FrameTransform of a planar pose: ``child`` at (x, y), turned by theta."""
    planar = planar_pose(x, y, theta)
    return {"timestamp": timestamp(seconds), "parent_frame_id": parent, "child_frame_id": child,
            "translation": planar["position"], "rotation": planar["orientation"]}


def heading(orientation: dict[str, float]) -> float:
    """The yaw of a quaternion about z."""
    return 2 * math.atan2(orientation["z"], orientation["w"])


# -- JSON Schemas as Foxglove's reader takes them -----------------------------------------
# Foxglove's MCAP reader (parseJsonSchema) wants every object to have ``properties`` and every
# field a ``type``, and takes no ``anyOf``, no ``$ref`` and no arrays of arrays. Pydantic's
# schemas have all four. The recorder writes a message type's schema ``shaped`` for it and each
# message in the matching form (``to_file``), which replay turns back (``from_file``):
# - an optional field is its type and absent when null (not required);
# - a field of any JSON value is a string holding that value's JSON text;
# - an array inside an array is an object {"values": [...]}.
BOXED = "array"  # the title of the object that holds an inner array
JSON_TEXT = {"type": "string", "contentMediaType": "application/json"}
STAMP_NOTE = ("seconds on the deployment clock: simulated time in a plan with a clock source,"
              " wall time otherwise; the MCAP log time is always wall time")


def shaped(schema: dict[str, Any]) -> dict[str, Any]:
    """``schema`` with references inlined and each rule above applied."""
    definitions = schema.get("$defs", {})

    def walk(node: Any, seen: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(node, dict):
            return dict(JSON_TEXT)
        if "$ref" in node:
            name = node["$ref"].rsplit("/", 1)[-1]
            if name in seen or name not in definitions:  # recursive or dangling
                return dict(JSON_TEXT)
            merged = {**definitions[name], **{k: v for k, v in node.items() if k != "$ref"}}
            return walk(merged, (*seen, name))
        node = {k: v for k, v in node.items() if k not in ("$defs", "default")}
        for union in ("anyOf", "oneOf"):
            if union in node:
                members = [m for m in node.pop(union) if m != {"type": "null"}]
                if len(members) != 1:  # a union of several types: its JSON text
                    return {**JSON_TEXT, **node}
                return {**walk(members[0], seen), **node}
        kind = node.get("type")
        if isinstance(kind, list):  # ["number", "null"]
            kinds = [k for k in kind if k != "null"]
            if len(kinds) != 1:
                return {**JSON_TEXT, **{k: v for k, v in node.items() if k != "type"}}
            kind = node["type"] = kinds[0]
        if kind is None:
            if "properties" in node:
                kind = node["type"] = "object"
            elif "items" in node or "prefixItems" in node:
                kind = node["type"] = "array"
            else:  # any JSON value
                return {**JSON_TEXT, **node}
        if kind == "object":
            node["properties"] = {name: walk(value, seen) for name, value in
                                  node.get("properties", {}).items()}
            if node.pop("additionalProperties", None) not in (None, False):
                return {**JSON_TEXT, **{k: v for k, v in node.items() if k not in
                                        ("type", "properties", "required")}}
            stamp = node["properties"].get("stamp")
            if stamp is not None and stamp.get("type") == "number":
                stamp.setdefault("description", STAMP_NOTE)
        elif kind == "array":
            items = node.pop("prefixItems", None)  # a tuple: typed as its first member
            item = walk(items[0] if items else node.get("items", {}), seen)
            if item.get("type") == "array":
                item = {"type": "object", "title": BOXED, "properties": {"values": item},
                        "required": ["values"]}
            node["items"] = item
        return node

    return walk(schema, ())


def to_file(value: Any, schema: dict[str, Any]) -> Any:
    """A message's JSON value in the form its ``shaped`` schema describes."""
    if schema.get("contentMediaType") == "application/json":
        return json.dumps(value, separators=(",", ":"))
    if isinstance(value, dict) and schema.get("type") == "object":
        fields = schema["properties"]
        return {k: to_file(v, fields[k]) if k in fields else v
                for k, v in value.items() if v is not None}
    if isinstance(value, list) and schema.get("type") == "array":
        item = schema["items"]
        if item.get("title") == BOXED:
            return [{"values": to_file(v, item["properties"]["values"])} for v in value]
        return [to_file(v, item) for v in value]
    return value


def from_file(value: Any, schema: dict[str, Any]) -> Any:
    """``to_file`` undone; the fields it left out come back through the type's defaults."""
    if schema.get("contentMediaType") == "application/json" and isinstance(value, str):
        return json.loads(value)
    if isinstance(value, dict) and schema.get("type") == "object":
        fields = schema["properties"]
        return {k: from_file(v, fields[k]) if k in fields else v for k, v in value.items()}
    if isinstance(value, list) and schema.get("type") == "array":
        item = schema["items"]
        if item.get("title") == BOXED:
            return [from_file(v["values"], item["properties"]["values"])
                    if isinstance(v, dict) else v for v in value]
        return [from_file(v, item) for v in value]
    return value
