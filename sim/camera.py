"""An off-board pinhole camera with pan, tilt, zoom and radial distortion (OpenCV's model).

World frame: x, y on the floor, z up. Pan turns the camera about the world's z axis (0 looks
along +y), tilt lowers it below the horizontal. Zoom multiplies the focal length of the base
horizontal field of view. The intrinsics follow the resolution, so the same camera can run at
640x480 or 5120x2880.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    width: int = 1920
    height: int = 1080
    position: tuple[float, float, float] = (0.0, -6.0, 4.5)  # m, in the world
    pan: float = 0.0  # rad about world z; 0 looks along +y
    tilt: float = 0.6435  # rad below the horizontal (this default looks at the origin)
    zoom: float = 1.0
    hfov: float = 1.2  # rad, horizontal field of view at zoom 1
    distortion: tuple[float, float] = (-0.05, 0.01)  # radial k1, k2

    @property
    def matrix(self) -> np.ndarray:
        focal = self.zoom * (self.width / 2) / np.tan(self.hfov / 2)
        return np.array([[focal, 0.0, self.width / 2], [0.0, focal, self.height / 2],
                         [0.0, 0.0, 1.0]])

    @property
    def rotation(self) -> np.ndarray:
        """World to camera (OpenCV axes: x right, y down, z along the view)."""
        forward = np.array([np.sin(self.pan) * np.cos(self.tilt),
                            np.cos(self.pan) * np.cos(self.tilt), -np.sin(self.tilt)])
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        return np.stack([right, down, forward])

    @property
    def coefficients(self) -> np.ndarray:
        return np.array([self.distortion[0], self.distortion[1], 0.0, 0.0])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) of world points (N, 3).

        Points behind the camera, or well outside its field of view (where the distortion
        polynomial no longer describes the lens), come out as NaN.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        rotation, matrix = self.rotation, self.matrix
        translation = -rotation @ np.asarray(self.position)
        pixels, _ = cv2.projectPoints(points, cv2.Rodrigues(rotation)[0], translation,
                                      matrix, self.coefficients)
        pixels = pixels.reshape(-1, 2)
        local = points @ rotation.T + translation
        depth = local[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            radius = np.hypot(local[:, 0], local[:, 1]) / depth
        corner = np.hypot(self.width / 2, self.height / 2) / matrix[0, 0]
        pixels[(depth <= 0.05) | ~(radius <= 1.25 * corner)] = np.nan
        return pixels
