"""Draws what the off-board camera sees: the floor, the Pioneer's body and its beacon.

The beacon is two coloured discs on the robot's top plate, green in front and magenta behind:
saturated hues that neither the grey floor nor the dark body has, so a detector can separate
them by colour alone, and two of them give the heading. Drawing is anti-aliased with sub-pixel
vertices, so a frame carries sub-pixel information about where the discs are, as a real lens
and sensor would. Per-frame lighting and sensor noise (and optional blur) come on top.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .camera import PinholeCamera

SUBPIXEL_BITS = 4  # OpenCV's `shift`: vertices in 1/16 pixel
NOISE_BANKS = 3  # noise images drawn once; each frame takes one at a random row offset
NOISE_ROWS = 64


@dataclass(frozen=True)
class Beacon:
    front: float = 0.15  # m ahead of the robot's centre
    rear: float = -0.15
    radius: float = 0.08
    height: float = 0.27  # m above the floor
    front_bgr: tuple[int, int, int] = (40, 190, 40)
    rear_bgr: tuple[int, int, int] = (190, 40, 190)


@dataclass(frozen=True)
class BeaconView:
    """Where the beacon's discs project, from the true pose: the detector's ground truth."""

    front: np.ndarray  # (u, v) px
    rear: np.ndarray

    @property
    def observation(self) -> np.ndarray:
        """(u, v, heading): the discs' midpoint and the rear-to-front angle, y up."""
        u, v = (self.front + self.rear) / 2
        du, dv = self.front - self.rear
        return np.array([u, v, np.arctan2(-dv, du)])


def _body_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Robot-frame points (N, 3) into the world."""
    x, y, theta = pose
    c, s = np.cos(theta), np.sin(theta)
    world = points.copy()
    world[:, 0] = x + c * points[:, 0] - s * points[:, 1]
    world[:, 1] = y + s * points[:, 0] + c * points[:, 1]
    return world


def beacon_view(camera: PinholeCamera, pose: np.ndarray, beacon: Beacon = Beacon()) -> BeaconView:
    centres = _body_points(np.asarray(pose, dtype=float),
                           np.array([[beacon.front, 0.0, beacon.height],
                                     [beacon.rear, 0.0, beacon.height]]))
    front, rear = camera.project(centres)
    return BeaconView(front, rear)


class Renderer:
    def __init__(self, camera: PinholeCamera, beacon: Beacon = Beacon(), noise: float = 2.0,
                 lighting: float = 0.03, blur: float = 0.0, seed: int = 0) -> None:
        self.camera, self.beacon = camera, beacon
        self.noise, self.lighting, self.blur = noise, lighting, blur
        self.rng = np.random.default_rng(seed)
        self.background = self._floor()
        self.banks = [self._noise_bank() for _ in range(NOISE_BANKS if noise > 0 else 0)]
        angles = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        self.disc = np.stack([beacon.radius * np.cos(angles), beacon.radius * np.sin(angles),
                              np.full_like(angles, beacon.height)], axis=1)
        half_l, half_w = 0.455 / 2, 0.381 / 2  # a Pioneer 3-DX's body, m
        self.body = np.array([[sx * half_l, sy * half_w, z] for sx in (-1, 1) for sy in (-1, 1)
                              for z in (0.0, beacon.height - 0.01)])

    def point(self, camera: PinholeCamera) -> None:
        """Pan, tilt or zoom the camera (same resolution): only the floor is drawn again."""
        if (camera.width, camera.height) != (self.camera.width, self.camera.height):
            raise ValueError("the resolution of a renderer's camera is fixed")
        self.camera = camera
        self.background = self._floor()

    def _floor(self) -> np.ndarray:
        cam = self.camera
        rows = np.linspace(0.85, 1.1, cam.height, dtype=np.float32)[:, None, None]  # light fall
        floor = np.clip(np.full((cam.height, cam.width, 3), (118, 122, 125), np.float32) * rows,
                        0, 255).astype(np.uint8)
        for along in range(-8, 9):  # a 1 m grid of tape lines on the floor
            steps = np.linspace(-8, 14, 400)
            for line in (np.stack([np.full_like(steps, along), steps, 0 * steps], 1),
                         np.stack([steps, np.full_like(steps, along), 0 * steps], 1)):
                pixels = cam.project(line)
                pixels = pixels[np.isfinite(pixels).all(axis=1)]
                if len(pixels) > 1:
                    cv2.polylines(floor, [self._fixed(pixels)], False, (92, 95, 98),
                                  max(1, cam.width // 960), cv2.LINE_AA, SUBPIXEL_BITS)
        return floor

    def _noise_bank(self) -> np.ndarray:
        shape = (self.camera.height + NOISE_ROWS, self.camera.width, 3)
        offset = 4 * self.noise  # uint8 noise around this, subtracted again after adding
        values = self.rng.normal(offset, self.noise, shape)
        return np.clip(values, 0, 2 * offset).astype(np.uint8)

    @staticmethod
    def _fixed(pixels: np.ndarray) -> np.ndarray:
        return np.round(pixels * (1 << SUBPIXEL_BITS)).astype(np.int32).reshape(-1, 1, 2)

    def render(self, pose: np.ndarray) -> np.ndarray:
        """A BGR frame of the robot at ``pose`` (x, y, theta)."""
        pose = np.asarray(pose, dtype=float)
        frame = self.background.copy()
        body = self.camera.project(_body_points(pose, self.body))
        if np.isfinite(body).all():
            hull = cv2.convexHull(self._fixed(body))
            cv2.fillConvexPoly(frame, hull, (48, 50, 54), cv2.LINE_AA, SUBPIXEL_BITS)
        for offset, colour in ((self.beacon.front, self.beacon.front_bgr),
                               (self.beacon.rear, self.beacon.rear_bgr)):
            disc = self.disc + np.array([offset, 0.0, 0.0])
            pixels = self.camera.project(_body_points(pose, disc))
            if np.isfinite(pixels).all():
                cv2.fillPoly(frame, [self._fixed(pixels)], colour, cv2.LINE_AA, SUBPIXEL_BITS)
        if self.lighting > 0:
            gain = 1.0 + self.rng.normal(0.0, self.lighting)
            frame = cv2.convertScaleAbs(frame, alpha=gain)
        if self.banks:
            bank = self.banks[self.rng.integers(len(self.banks))]
            row = int(self.rng.integers(NOISE_ROWS))
            cv2.add(frame, bank[row:row + self.camera.height], dst=frame)
            cv2.subtract(frame, (4 * self.noise,) * 3, dst=frame)  # type: ignore[call-overload]
        if self.blur > 0:
            frame = cv2.GaussianBlur(frame, (0, 0), self.blur)
        return frame
