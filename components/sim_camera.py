"""SimCamera: the off-board PTZ camera, rendering the true pose at a frame rate.

Each frame is stamped with its capture instant and published ``latency`` seconds later (both
on the deployment clock), JPEG-compressed as IP cameras deliver it, or raw. Pan, tilt and zoom
are attributes: `zccm config set camera pan 0.2` moves the camera while it runs.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np
from pydantic import Field
from scipy.spatial.transform import Rotation

from zccm import Component, EventSink, EventSource
from zccm.interfaces.thesis import Pose2D
from zccm.interfaces.vision import CameraModel, Image
from zccm.sim.camera import PinholeCamera
from zccm.sim.render import Renderer

from .images import encode

POINTING = {"pan", "tilt", "zoom", "position", "hfov", "distortion"}


def camera_model(camera: PinholeCamera, stamp: float) -> CameraModel:
    """The camera's calibration and pose, as a CameraModel message."""
    k1, k2 = camera.distortion
    x, y, z, w = Rotation.from_matrix(camera.rotation.T).as_quat()
    return CameraModel(stamp=stamp, width=camera.width, height=camera.height,
                       K=camera.matrix.ravel().tolist(), D=[k1, k2, 0.0, 0.0, 0.0],
                       position=camera.position, orientation=(x, y, z, w))


class SimCamera(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        width: int = Field(1920, gt=0)
        height: int = Field(1080, gt=0)
        fps: float = Field(15.0, gt=0)
        latency: float = Field(0.1, ge=0)  # s from capture to publication
        jpeg_quality: int = Field(90, ge=1, le=100)
        raw: bool = False  # bgr8 instead of JPEG
        position: tuple[float, float, float] = PinholeCamera.position
        pan: float = PinholeCamera.pan
        tilt: float = PinholeCamera.tilt
        zoom: float = PinholeCamera.zoom
        hfov: float = PinholeCamera.hfov
        distortion: tuple[float, float] = PinholeCamera.distortion
        noise: float = 2.0  # sensor noise, grey levels
        lighting: float = 0.03  # relative std. dev. of the per-frame gain
        blur: float = 0.0  # Gaussian sigma, px
        seed: int = 0

        @property
        def frame_bytes(self) -> int:
            """The largest frame, raw: what the shared-memory pool is sized for."""
            return self.width * self.height * 3

    pose = EventSink(Pose2D)
    image = EventSource(Image, max_bytes="frame_bytes")
    model = EventSource(CameraModel)  # at start, once a second and when it is repointed

    def configure(self) -> None:
        a = self.attributes
        self.renderer = Renderer(self._camera(), noise=a.noise, lighting=a.lighting,
                                 blur=a.blur, seed=a.seed)
        self.poses: deque[Pose2D] = deque(maxlen=512)
        self.repoint = threading.Event()

    def _camera(self) -> PinholeCamera:
        a = self.attributes
        return PinholeCamera(a.width, a.height, a.position, a.pan, a.tilt, a.zoom, a.hfov,
                             a.distortion)

    def attributes_changed(self, names: set[str]) -> None:
        if names & POINTING:
            self.repoint.set()

    def on_pose(self, pose: Pose2D) -> None:
        self.poses.append(pose)

    def _pose_at(self, instant: float) -> np.ndarray | None:
        """The last true pose at or before ``instant``."""
        chosen = None
        for pose in list(self.poses):
            if pose.stamp > instant:
                break
            chosen = pose
        return None if chosen is None else np.array([chosen.x, chosen.y, chosen.theta])

    def run(self) -> None:
        a = self.attributes
        pending: deque[tuple[float, Image]] = deque()
        capture = self.now()
        described = -np.inf
        while not self.stopping:
            if self.repoint.is_set():
                self.repoint.clear()
                self.renderer.point(self._camera())
                described = -np.inf
            now = self.now()
            if now - described >= 1.0:
                self.model.push(camera_model(self._camera(), now))
                described = now
            if now >= capture:
                pose = self._pose_at(capture)
                if pose is not None:
                    frame = self.renderer.render(pose)
                    image = encode(frame, capture, a.raw, a.jpeg_quality)
                    pending.append((capture + a.latency, image))
                capture += 1.0 / a.fps
                if capture < now:  # fell behind: the next frame is the next one due
                    capture = now + 1.0 / a.fps
            while pending and pending[0][0] <= self.now():
                self.image.push(pending.popleft()[1])
            due = min(capture, pending[0][0]) if pending else capture
            self.sleep(max(0.0, due - self.now()))
