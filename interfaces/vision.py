"""Camera frames: what an IP PTZ camera delivers (JPEG) or a raw BGR buffer."""

from __future__ import annotations

from typing import Literal

from zccm import Message


class Image(Message):
    """One frame; ``data`` travels as raw bytes, the rest as its header."""

    stamp: float  # capture time on the deployment clock, s
    format: Literal["jpeg", "bgr8"]
    width: int
    height: int
    frame_id: str = "camera"
    data: bytes
