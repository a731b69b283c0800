"""Camera: frames from real hardware through OpenCV, in the same Image type as SimCamera.

``source`` is a device index ("0"), a video file or a network stream URL (rtsp://, http://).
A file is paced at its own frame rate (``realtime``) or read as fast as it decodes; at its end
the instance finishes, or starts again with ``loop``. Frames are stamped when read: OpenCV
gives no capture time for devices and streams.
"""

from __future__ import annotations

import cv2
from pydantic import Field

from zccm import Component, EventSource
from zccm.interfaces.vision import Image

from .images import encode


class Camera(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        source: str = "0"
        realtime: bool = True  # files: at their frame rate
        loop: bool = False  # files: from the start again at the end
        jpeg_quality: int = Field(90, ge=1, le=100)
        raw: bool = False

    image = EventSource(Image)  # a plan reading a file sets `finite: true` to end with it

    def _open(self) -> cv2.VideoCapture:
        source = self.attributes.source
        capture = cv2.VideoCapture(int(source) if source.isdigit() else source)
        if not capture.isOpened():
            raise RuntimeError(f"camera source '{source}' does not open (no such device, "
                               "file or stream, or no codec for it)")
        return capture

    def run(self) -> None:
        a = self.attributes
        capture = self._open()
        period = 1.0 / (capture.get(cv2.CAP_PROP_FPS) or 30.0)
        frames = 0
        next_frame = self.now()
        try:
            while not self.stopping:
                ok, frame = capture.read()
                if not ok:
                    if a.loop and frames:
                        capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
                        continue
                    break
                frames += 1
                self.image.push(encode(frame, self.now(), a.raw, a.jpeg_quality))
                if a.realtime:
                    next_frame += period
                    self.sleep(max(0.0, next_frame - self.now()))
        finally:
            capture.release()
        self.log.info("%d frames from %s", frames, a.source)
        self.finish({"frames": frames})
