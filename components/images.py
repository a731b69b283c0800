"""Frames to and from the bytes of an ``Image``: JPEG (what IP cameras send) or raw BGR."""

from __future__ import annotations

import cv2
import numpy as np

from zccm.interfaces.vision import Image

REDUCED = {2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4,
           8: cv2.IMREAD_REDUCED_COLOR_8}


def encode(frame: np.ndarray, stamp: float, raw: bool = False, quality: int = 90,
           frame_id: str = "camera") -> Image:
    height, width = frame.shape[:2]
    if raw:
        return Image(stamp=stamp, format="bgr8", width=width, height=height, frame_id=frame_id,
                     data=np.ascontiguousarray(frame).tobytes())
    ok, data = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"cannot JPEG-encode a {width}x{height} frame")
    return Image(stamp=stamp, format="jpeg", width=width, height=height, frame_id=frame_id,
                 data=data.tobytes())


def reduction(width: int, max_width: int) -> int:
    """The JPEG decoder's downscale (1, 2, 4, 8) that brings ``width`` within ``max_width``."""
    scale = 1
    while width / scale > max_width and scale < 8:
        scale *= 2
    return scale


def decode(image: Image, max_width: int = 100_000) -> tuple[np.ndarray | None, int]:
    """(frame, scale), the frame None when the bytes are not a frame of the stated size.

    A JPEG wider than ``max_width`` is decoded at 1/2, 1/4 or 1/8 of its size, which
    libjpeg does far faster than decoding it whole (the DCT is scaled, not the pixels).
    """
    if image.format == "bgr8":
        expected = image.width * image.height * 3
        if image.width <= 0 or image.height <= 0 or len(image.data) != expected:
            return None, 1
        return np.frombuffer(image.data, np.uint8).reshape(image.height, image.width, 3), 1
    scale = reduction(image.width, max_width)
    buffer = np.frombuffer(image.data, np.uint8)
    if buffer.size == 0:
        return None, scale
    frame = cv2.imdecode(buffer, REDUCED.get(scale, cv2.IMREAD_COLOR))
    return frame, scale


def to_full_size(pixels: np.ndarray, scale: int) -> np.ndarray:
    """Pixel coordinates in a frame decoded at 1/scale, in the full frame's pixels."""
    return (np.asarray(pixels, dtype=float) + 0.5) * scale - 0.5
