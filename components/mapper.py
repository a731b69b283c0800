"""Mapper: fits phi: s -> z to the exploration dataset and serves it as a facet."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field, field_validator

from zccm import Component, EventSink, EventSource, Facet
from zccm.algorithms.rbf import RbfMap, fit, fit_errors
from zccm.interfaces.thesis import ExplorationDataset, FitReport, Mapping


def time_axis(model: RbfMap, observations: np.ndarray, chained: np.ndarray,
              points: int = 25) -> np.ndarray:
    """Sensor values where phi(s) = (tau, 0, 0), for tau across the explored range.
    scipy.optimize is imported here, when a map is drawn: it costs a second of CPU to every
    process that loads the plan's components."""
    from scipy.optimize import least_squares

    taus = np.linspace(chained[:, 0].min(), chained[:, 0].max(), points)
    curve = []
    for tau in taus:
        target = np.array([tau, 0.0, 0.0])
        guess = observations[np.argmin(np.linalg.norm(chained - target, axis=1))]
        solved = least_squares(lambda s, t=target: model(s) - t, guess)
        curve.append(solved.x)
    return np.array(curve)


class Mapper(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        kernels_per_axis: int = Field(6, ge=2)
        sigma_scale: float = Field(1.4, gt=0)  # sigma = grid spacing x this, in scaled sensor units
        regularisation: float | None = Field(None, ge=0)  # None: chosen by leave-one-out
        # weight of the observations at the exploration origin
        origin_weight: float = Field(100.0, gt=0)
        load: str | None = None  # a saved map to serve without exploring
        save: str = "map.json"  # in the results folder; "" to not save

        @field_validator("load")
        @classmethod
        def readable(cls, value: str | None) -> str | None:
            if value is not None:
                RbfMap.load(Path(value))  # refuses, naming the file, before anything starts
            return value

    dataset = EventSink(ExplorationDataset)
    fit = EventSource(FitReport)
    mapping = Facet(Mapping)

    def configure(self) -> None:
        self.model: RbfMap | None = None
        if self.attributes.load:
            path = Path(self.attributes.load)
            self.model = RbfMap.load(path if path.is_absolute() else Path.cwd() / path)

    def on_dataset(self, data: ExplorationDataset) -> None:
        s, z = np.array(data.observations), np.array(data.chained)
        if data.for_fit:
            chosen = np.array(data.for_fit, dtype=bool)
            s, z = s[chosen], z[chosen]
        a = self.attributes
        self.model = fit(s, z, a.kernels_per_axis, a.sigma_scale, a.regularisation,
                         a.origin_weight)
        self.model.mixing = np.array(data.mixing)
        if a.save:
            self.model.save(self.out_dir / a.save)
            (self.out_dir / "dataset.json").write_text(data.model_dump_json())
        worst, rms, axes = fit_errors(self.model, s, z)
        centres = self.model.centre + self.model.scale * self.model.kernels
        self.fit.push(FitReport(max_error=worst, rms_error=rms, max_error_axes=axes,
                                kernels=len(self.model.kernels),
                                sigma=self.model.sigma, observations=len(s),
                                kernel_centres=centres.tolist(),
                                time_axis=time_axis(self.model, s, z).tolist()))
        self.log.info("fitted %d kernels to %d observations: max error %.4f, rms %.4f",
                      len(self.model.kernels), len(s), worst, rms)

    def to_chained(self, s: list[float]) -> list[float]:
        if self.model is None:
            raise RuntimeError("no map fitted or loaded yet")
        return self.model(np.array(s)).tolist()

    def inputs(self) -> list[list[float]]:
        if self.model is None:
            raise RuntimeError("no map fitted or loaded yet")
        return self.model.mixing.tolist()
