"""Camera frames: what an IP PTZ camera delivers (JPEG) or a raw BGR buffer."""

from __future__ import annotations

from typing import Any, Literal

from zccm import Message
from zccm.model import foxglove, ros2


class Image(Message):
    """One frame; ``data`` travels as raw bytes, the rest as its header."""

    __type_name__ = "vision.Image"
    __foxglove_schemas__ = ("foxglove.CompressedImage", "foxglove.RawImage")
    __wire_aliases__ = ("zccm.interfaces.vision.Image",)  # release 0.1

    stamp: float  # capture time on the deployment clock, s
    format: Literal["jpeg", "bgr8"]
    width: int
    height: int
    frame_id: str = "camera"
    data: bytes

    def to_foxglove(self) -> tuple[str, dict[str, Any]]:
        shape: dict[str, Any] = {"timestamp": foxglove.timestamp(self.stamp),
                                 "frame_id": self.frame_id,
                                 "data": foxglove.encode_bytes(self.data),
                                 **foxglove.exact_stamp(self.stamp)}
        if self.format == "jpeg":
            return "foxglove.CompressedImage", {**shape, "format": "jpeg"}
        return "foxglove.RawImage", {**shape, "width": self.width, "height": self.height,
                                     "encoding": "bgr8", "step": self.width * 3}

    def to_ros2(self) -> tuple[str, dict[str, Any]]:
        header = ros2.header(self.stamp, self.frame_id)
        if self.format == "jpeg":
            return "sensor_msgs/msg/CompressedImage", {"header": header, "format": "jpeg",
                                                   "data": self.data}
        return "sensor_msgs/msg/Image", {"header": header, "height": self.height,
                                         "width": self.width, "encoding": self.format,
                                         "is_bigendian": 0, "step": self.width * 3,
                                         "data": self.data}

    @classmethod
    def from_foxglove(cls, shape: dict[str, Any]) -> Image:
        data = foxglove.decode_bytes(shape["data"])
        stamp = foxglove.stamp_of(shape)
        if "format" in shape:
            width, height = _jpeg_size(data)
            return cls(stamp=stamp, format="jpeg", width=width, height=height,
                       frame_id=shape["frame_id"], data=data)
        return cls(stamp=stamp, format="bgr8",
                   width=shape["width"], height=shape["height"], frame_id=shape["frame_id"],
                   data=data)


class CameraModel(Message):
    """A pinhole camera's calibration and where it stands: for Foxglove's Image panel (its
    CameraCalibration) and 3D panel (the frame world -> ``frame_id``, OpenCV's axes: x right,
    y down, z along the view)."""

    __type_name__ = "vision.CameraModel"
    __foxglove_schemas__ = ("foxglove.CameraCalibration",)

    stamp: float  # the deployment clock
    frame_id: str = "camera"
    width: int
    height: int
    K: list[float]  # 3x3, row major
    D: list[float]  # plumb_bob: k1, k2, p1, p2, k3
    position: tuple[float, float, float]  # m, in the world
    orientation: tuple[float, float, float, float]  # x, y, z, w of the camera frame

    def to_foxglove(self) -> tuple[str, dict[str, Any]]:
        fx, _, cx, _, fy, cy = self.K[:6]
        return "foxglove.CameraCalibration", {
            "timestamp": foxglove.timestamp(self.stamp), "frame_id": self.frame_id,
            "width": self.width, "height": self.height, "distortion_model": "plumb_bob",
            "D": self.D, "K": self.K, "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            "P": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            **foxglove.exact_stamp(self.stamp),
            "zccm_pose": {"position": list(self.position),
                          "orientation": list(self.orientation)}}

    def to_ros2(self) -> tuple[str, dict[str, Any]]:
        """sensor_msgs/msg/CameraInfo (plumb_bob, no rectification)."""
        fx, _, cx, _, fy, cy = self.K[:6]
        return "sensor_msgs/msg/CameraInfo", {
            "header": ros2.header(self.stamp, self.frame_id), "height": self.height,
            "width": self.width, "distortion_model": "plumb_bob", "d": list(self.D),
            "k": list(self.K), "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            "p": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0,
                    "do_rectify": False}}

    def ros2_extras(self) -> list[tuple[str, str, dict[str, Any]]]:
        """The camera's frame on /tf: world -> ``frame_id`` (it pans and tilts)."""
        return [("/tf", "tf2_msgs/msg/TFMessage", {"transforms": [ros2.transform(
            self.stamp, "world", self.frame_id, self.position, self.orientation)]})]

    @classmethod
    def from_foxglove(cls, shape: dict[str, Any]) -> CameraModel:
        pose = shape["zccm_pose"]
        return cls(stamp=foxglove.stamp_of(shape), frame_id=shape["frame_id"],
                   width=shape["width"], height=shape["height"], K=shape["K"], D=shape["D"],
                   position=tuple(pose["position"]), orientation=tuple(pose["orientation"]))

    def foxglove_extras(self) -> list[tuple[str, str, dict[str, Any]]]:
        """The camera's frame for Foxglove's 3D panel: world -> ``frame_id``."""
        x, y, z = self.position
        qx, qy, qz, qw = self.orientation
        return [("tf", "foxglove.FrameTransform", {
            "timestamp": foxglove.timestamp(self.stamp), "parent_frame_id": "world",
            "child_frame_id": self.frame_id, "translation": {"x": x, "y": y, "z": z},
            "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}})]


class BeaconDetection(Message):
    """The beacon's two discs as the detector found them in a frame, in that frame's pixels:
    for Foxglove's Image panel, as annotations over the image."""

    __type_name__ = "vision.BeaconDetection"
    __foxglove_schemas__ = ("foxglove.ImageAnnotations",)

    stamp: float  # the frame's capture stamp
    frame_id: str = "camera"
    front: tuple[float, float]  # px
    rear: tuple[float, float]
    radius: float  # px
    confidence: float

    def to_foxglove(self) -> tuple[str, dict[str, Any]]:
        when = foxglove.timestamp(self.stamp)

        def disc(centre: tuple[float, float], rgb: tuple[float, float, float]) -> dict:
            return {"timestamp": when, "position": {"x": centre[0], "y": centre[1]},
                    "diameter": 2 * self.radius + 6, "thickness": 2.0,
                    "fill_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0},
                    "outline_color": {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": 1.0}}

        middle = {"x": (self.front[0] + self.rear[0]) / 2,
                  "y": (self.front[1] + self.rear[1]) / 2}
        return "foxglove.ImageAnnotations", {
            "circles": [disc(self.front, (1.0, 0.2, 0.2)), disc(self.rear, (0.2, 0.4, 1.0))],
            "points": [{"timestamp": when, "type": 3, "thickness": 2.0,
                        "points": [{"x": self.rear[0], "y": self.rear[1]},
                                   {"x": self.front[0], "y": self.front[1]}],
                        "outline_color": {"r": 1.0, "g": 1.0, "b": 0.2, "a": 1.0},
                        "outline_colors": [],
                        "fill_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0}}],
            "texts": [{"timestamp": when, "position": middle,
                       "text": f"{self.confidence:.2f}", "font_size": 14.0,
                       "text_color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
                       "background_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.5}}],
            **foxglove.exact_stamp(self.stamp),
            "zccm_detection": {"frame_id": self.frame_id, "radius": self.radius,
                               "confidence": self.confidence}}

    def to_ros2(self) -> tuple[str, dict[str, Any]]:
        """The front disc as visualization_msgs/msg/ImageMarker (image_view and Foxglove
        draw them over the image); the rear disc and the line between come beside it."""
        return "visualization_msgs/msg/ImageMarker", self._marker(0, 0, [self.front],
                                                                  (1.0, 0.2, 0.2))

    def ros2_extras(self) -> list[tuple[str, str, dict[str, Any]]]:
        return [("", "visualization_msgs/msg/ImageMarker",
                 self._marker(1, 0, [self.rear], (0.2, 0.4, 1.0))),
                ("", "visualization_msgs/msg/ImageMarker",
                 self._marker(2, 1, [self.rear, self.front], (1.0, 1.0, 0.2)))]

    def _marker(self, number: int, kind: int, at: list[tuple[float, float]],
                rgb: tuple[float, float, float]) -> dict[str, Any]:
        """A circle (``kind`` 0) at ``at[0]``, or a line strip (1) through ``at``; each
        replaces the one of the frame before (same ns and id, kept until then)."""
        color = {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": 1.0}
        points = [{"x": x, "y": y, "z": 0.0} for x, y in at]
        return {"header": ros2.header(self.stamp, self.frame_id), "ns": "beacon",
                "id": number, "type": kind, "action": 0,
                "position": points[0] if kind == 0 else {"x": 0.0, "y": 0.0, "z": 0.0},
                "scale": float(self.radius + 3) if kind == 0 else 2.0,
                "outline_color": color, "filled": 0,
                "fill_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0},
                "lifetime": {"sec": 0, "nanosec": 0},
                "points": [] if kind == 0 else points, "outline_colors": []}

    @classmethod
    def from_foxglove(cls, shape: dict[str, Any]) -> BeaconDetection:
        front, rear = (shape["circles"][k]["position"] for k in (0, 1))
        kept = shape["zccm_detection"]
        return cls(stamp=foxglove.stamp_of(shape), frame_id=kept["frame_id"],
                   front=(front["x"], front["y"]), rear=(rear["x"], rear["y"]),
                   radius=kept["radius"], confidence=kept["confidence"])


def _jpeg_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a JPEG's start-of-frame marker; (0, 0) if there is none."""
    index = 2
    while index + 9 < len(data):
        if data[index] != 0xFF:
            index += 1
            continue
        marker = data[index + 1]
        length = int.from_bytes(data[index + 2:index + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            height = int.from_bytes(data[index + 5:index + 7], "big")
            width = int.from_bytes(data[index + 7:index + 9], "big")
            return width, height
        index += 2 + length
    return 0, 0
