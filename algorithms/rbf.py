"""Gaussian RBF map phi: s -> z, fitted in one shot by regularised least squares.

    theta = (Q^T Q + lambda I)^-1 Q^T z      (the slide's minus sign is a typo)

Sensor coordinates are first scaled per axis to [-1, 1] over the observations, so one sigma
serves maps whose axes differ by orders of magnitude (H3's theta^3 beside x + e^y). Kernel
centres sit on a regular grid over that box; sigma = grid spacing x ``sigma_scale``. A linear
tail (1, s) beside the kernels carries the map's trend, so the kernels only fit the bends.

The observations at the exploration origin, the goal of control, weigh ``origin_weight`` times
the others, so that phi is right where the robot must stop (docs/method.md).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class RbfMap:
    centre: np.ndarray  # (3,) offset of the sensor scaling
    scale: np.ndarray  # (3,) half-range of the sensor scaling
    kernels: np.ndarray  # (P, 3) centres, in scaled coordinates
    sigma: float  # in scaled coordinates: the typical width
    weights: np.ndarray  # (P + 4, 3)
    mixing: np.ndarray = field(default_factory=lambda: np.eye(2))  # the inputs it was learned in

    def features(self, s: np.ndarray) -> np.ndarray:
        u = (np.atleast_2d(s) - self.centre) / self.scale
        distances = ((u[:, None, :] - self.kernels[None, :, :]) ** 2).sum(axis=-1)
        gauss = np.exp(-distances / (2 * self.sigma**2))
        return np.hstack([gauss, np.ones((len(u), 1)), u])

    def __call__(self, s: np.ndarray) -> np.ndarray:
        z = self.features(s) @ self.weights
        return z[0] if np.ndim(s) == 1 else z

    def save(self, path: Path) -> None:
        fields = {k: np.asarray(v).tolist() for k, v in self.__dict__.items()}
        path.write_text(json.dumps({"format": "zccm-rbf-1", **fields}))

    @classmethod
    def load(cls, path: Path) -> RbfMap:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: cannot read a map: {exc}") from None
        if not isinstance(data, dict) or data.get("format") != "zccm-rbf-1":
            raise ValueError(f"{path}: not a zccm RBF map")
        return cls(np.array(data["centre"]), np.array(data["scale"]), np.array(data["kernels"]),
                   float(data["sigma"]), np.array(data["weights"]),
                   np.array(data.get("mixing", np.eye(2).tolist())))


REGULARISATIONS = np.logspace(-8, 1, 28)  # lambda, from near interpolation to strong smoothing


def fit(s: np.ndarray, z: np.ndarray, kernels_per_axis: int = 6, sigma_scale: float = 1.4,
        regularisation: float | None = None, origin_weight: float = 100.0) -> RbfMap:
    """theta = (Q^T W Q + lambda I)^-1 Q^T W z; W weighs the observations at z = 0.

    With ``regularisation`` None, lambda is the one of REGULARISATIONS with the least
    leave-one-out error (in closed form for ridge regression): on clean observations that
    is near interpolation, on noisy ones it smooths as much as the noise asks, where a
    fixed small lambda would fit the noise (more kernels than observations)."""
    s, z = np.asarray(s, dtype=float), np.asarray(z, dtype=float)
    w = np.where(np.linalg.norm(z, axis=1) < 1e-9, origin_weight, 1.0)
    low, high = s.min(axis=0), s.max(axis=0)
    centre = (low + high) / 2
    scale = np.where(high > low, (high - low) / 2, 1.0)
    axis = np.linspace(-1, 1, kernels_per_axis)
    kernels = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    spacing = 2 / (kernels_per_axis - 1) if kernels_per_axis > 1 else 1.0
    model = RbfMap(centre, scale, kernels, spacing * sigma_scale, np.zeros((len(kernels) + 4, 3)))
    q = model.features(s)
    weighted = q * w[:, None]
    gram, moments = q.T @ weighted, weighted.T @ z
    identity = np.eye(q.shape[1])
    if regularisation is not None:
        model.weights = np.linalg.solve(gram + regularisation * identity, moments)
        return model
    best = np.inf
    for candidate in REGULARISATIONS:
        inverse = np.linalg.inv(gram + candidate * identity)
        weights = inverse @ moments
        leverage = np.einsum("ij,jk,ik->i", q, inverse, weighted)
        residuals = (q @ weights - z) / np.maximum(1.0 - leverage, 1e-9)[:, None]
        error = float(np.sum(w[:, None] * residuals**2))
        if error < best:
            best, model.weights = error, weights
    return model


def fit_errors(model: RbfMap, s: np.ndarray, z: np.ndarray) -> tuple[float, float, list[float]]:
    """(max, rms) of |phi(s_i) - z_i| over the observations, and the max per axis of z."""
    residuals = model(np.asarray(s)) - np.asarray(z)
    errors = np.linalg.norm(residuals, axis=1)
    axes = np.abs(residuals).max(axis=0)
    return float(errors.max()), float(np.sqrt((errors**2).mean())), axes.tolist()

