"""Finds the two-disc beacon in a frame: s = (u, v, heading) with sub-pixel centroids.

Colour separates the discs from everything else (HSV hue ranges with a saturation floor). Once
found, only a window around the last detection is searched, which is what makes 1080p and 5K
affordable: a whole-frame HSV pass costs more than the rest of the pipeline together. Without
a window (the first frame, or after a miss) the frame is searched at a quarter of its size and
the candidates refined at full size. Centroids weigh each pixel by its saturation above the
floor, so the anti-aliased rim of a disc counts for the part of it the disc covers.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

COARSE = 4  # downscale of the whole-frame search


@dataclass(frozen=True)
class DetectorConfig:
    front_hue: tuple[int, int] = (45, 75)  # OpenCV hue, 0-179: green
    rear_hue: tuple[int, int] = (135, 165)  # magenta
    min_saturation: int = 70  # below: floor and body
    full_saturation: int = 160  # weight 1 from here up
    min_value: int = 60
    min_area: float = 12.0  # px of disc at full size
    window: float = 2.5  # search window half-size, in disc separations
    min_confidence: float = 0.5


@dataclass(frozen=True)
class Detection:
    front: np.ndarray  # (u, v) px, full frame
    rear: np.ndarray
    confidence: float
    radius: float = 0.0  # px: the discs' mean radius, from their areas

    @property
    def observation(self) -> np.ndarray:
        u, v = (self.front + self.rear) / 2
        du, dv = self.front - self.rear
        return np.array([u, v, np.arctan2(-dv, du)])


@dataclass(frozen=True)
class _Blob:
    centre: np.ndarray
    area: float


class BeaconFinder:
    """Stateful: it remembers the last detection's window. ``reset()`` forgets it."""

    def __init__(self, config: DetectorConfig | None = None) -> None:
        self.config = config or DetectorConfig()
        self.window: tuple[int, int, int, int] | None = None  # x0, y0, x1, y1

    def reset(self) -> None:
        self.window = None

    def detect(self, frame: np.ndarray) -> Detection | None:
        if frame is None or frame.ndim != 3 or frame.shape[2] != 3 or frame.size == 0:
            return None
        if self.window is not None:
            found = self._in_window(frame, self.window)
            if found is not None:
                return found
        self.window = None
        for window in self._candidates(frame):
            found = self._in_window(frame, window)
            if found is not None:
                return found
        return None

    def _candidates(self, frame: np.ndarray) -> list[tuple[int, int, int, int]]:
        """Windows around front discs found in a quarter-size copy of the frame."""
        small = cv2.resize(frame, None, fx=1 / COARSE, fy=1 / COARSE,
                           interpolation=cv2.INTER_AREA)
        c = self.config
        blobs = self._blobs(cv2.cvtColor(small, cv2.COLOR_BGR2HSV), c.front_hue,
                            c.min_area / COARSE**2 / 4)
        height, width = frame.shape[:2]
        windows = []
        for blob in blobs[:3]:
            u, v = blob.centre * COARSE
            half = max(24.0, 12 * np.sqrt(blob.area) * COARSE)
            windows.append(_clip(u - half, v - half, u + half, v + half, width, height))
        return windows

    def _in_window(self, frame: np.ndarray, window: tuple[int, int, int, int]
                   ) -> Detection | None:
        c = self.config
        x0, y0, x1, y1 = window
        hsv = cv2.cvtColor(frame[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
        fronts = self._blobs(hsv, c.front_hue, c.min_area)
        rears = self._blobs(hsv, c.rear_hue, c.min_area)
        if not fronts or not rears:
            return None
        front, rear = fronts[0], rears[0]
        offset = np.array([x0, y0], dtype=float)
        radius = float(np.sqrt((front.area + rear.area) / (2 * np.pi)))
        detection = Detection(front.centre + offset, rear.centre + offset,
                              _confidence(front, rear), radius)
        if detection.confidence < c.min_confidence:
            return None
        separation = float(np.linalg.norm(detection.front - detection.rear))
        u, v = (detection.front + detection.rear) / 2
        half = c.window * separation + 8
        height, width = frame.shape[:2]
        self.window = _clip(u - half, v - half, u + half, v + half, width, height)
        return detection

    def _blobs(self, hsv: np.ndarray, hue: tuple[int, int], min_area: float) -> list[_Blob]:
        """Blobs of one hue, largest first, with saturation-weighted centroids."""
        c = self.config
        mask = cv2.inRange(hsv, (hue[0], c.min_saturation // 2, c.min_value),
                           (hue[1], 255, 255))
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        blobs = []
        floor, span = c.min_saturation / 2, c.full_saturation - c.min_saturation / 2
        for label in range(1, count):
            x, y, w, h, pixels = stats[label]
            if pixels < min_area:
                continue
            saturation = hsv[y:y + h, x:x + w, 1].astype(np.float32)
            ramp = np.clip((saturation - floor) / span, 0, 1)
            weights = ramp * (labels[y:y + h, x:x + w] == label)
            area = float(weights.sum())
            if area < min_area:
                continue
            rows, cols = np.mgrid[y:y + h, x:x + w]
            centre = np.array([(weights * cols).sum(), (weights * rows).sum()]) / area
            blobs.append(_Blob(centre, area))
        return sorted(blobs, key=lambda b: -b.area)


def _confidence(front: _Blob, rear: _Blob) -> float:
    """1 for two discs of like size about 2-6 radii apart; falls off outside that."""
    ratio = min(front.area, rear.area) / max(front.area, rear.area)
    radius = np.sqrt((front.area + rear.area) / (2 * np.pi))
    spacing = float(np.linalg.norm(front.centre - rear.centre)) / max(radius, 1e-9)
    spacing_score = 1.0 if 1.5 <= spacing <= 8.0 else 0.0
    return float(min(1.0, 2 * ratio) * spacing_score)


def _clip(x0: float, y0: float, x1: float, y1: float, width: int,
          height: int) -> tuple[int, int, int, int]:
    return (max(0, int(x0)), max(0, int(y0)), min(width, int(np.ceil(x1))),
            min(height, int(np.ceil(y1))))
