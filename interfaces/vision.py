"""Camera frames: what an IP PTZ camera delivers (JPEG) or a raw BGR buffer."""

from __future__ import annotations

from typing import Any, Literal

from zccm import Message, foxglove


class Image(Message):
    """One frame; ``data`` travels as raw bytes, the rest as its header."""

    __type_name__ = "vision.Image"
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
