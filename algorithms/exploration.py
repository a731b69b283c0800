"""Stage 1 (Jacobians, the virtual input) and Stage 2 (the fixed exploration pattern).

Plain code over a ``Probe``: something that can apply an input for a duration and observe
the sensors. The Explorer component (zccm.components.explorer) is such a probe over Zenoh;
tests use a simulated robot directly. The same inputs are applied to the equivalent
chained-form system

    z' = g1(z) u1 + g2 u2,   g1 = [1, 0, z2],  g2 = [0, 1, 0],

whose state is recorded beside every observation. The virtual input u(3) (rotate by psi*,
drive, rotate back) acts in the equivalent system along dz3 at unit rate: that is what its
normalisation means (see docs/method.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict

from .time_axis import chained_step


class Probe(Protocol):
    def move(self, u1: float, u2: float, duration: float) -> None: ...

    def observe(self) -> np.ndarray: ...


class ExplorationConfig(BaseModel):
    """The exploration's settings; the Explorer component's attributes extend this model."""

    model_config = ConfigDict(extra="forbid")
    speed: float = 1.0  # |u1| while exploring
    turn: float = 1.0  # |u2| while exploring
    jacobian_samples: int = 9  # per axis, Stage 1
    jacobian_step: float = 0.02  # s of input between Jacobian samples
    search_step: float = np.pi / 9  # s of rotation between candidate directions
    search_drive: float = 0.1  # s of driving to measure each candidate
    samples_per_axis: int = 5  # Stage 2
    ranges: tuple[float, float, float] = (2.25, 1.2, 2.0)  # z1 (drive), z2 (turn), z3 (virtual)
    order: tuple[int, int, int] = (2, 0, 1)  # outermost first: virtual, drive, turn
    decouple: bool = False  # find the input mix that drives without turning and turns in place
    decouple_turn: float = 0.5  # s of rotation between the two Jacobian measurements
    decouple_samples: int = 5


@dataclass
class VirtualInput:
    rotation: float  # s of rotation at +turn to reach the direction psi*
    drive_per_unit: float  # s of driving per unit of z3
    jacobians: np.ndarray  # columns j1, j2, j3 in sensor space
    mixing: np.ndarray  # (2, 2): physical (u1, u2) = mixing @ (drive, turn)


@dataclass
class Dataset:
    observations: list[np.ndarray] = field(default_factory=list)
    chained: list[np.ndarray] = field(default_factory=list)
    stage: list[int] = field(default_factory=list)
    # False for the search for psi*: those observations, taken at headings up to pi, measure
    # the drive's effect; they lie outside the explored region and are not fitted
    for_fit: list[bool] = field(default_factory=list)

    def add(self, s: np.ndarray, z: np.ndarray, stage: int, for_fit: bool = True) -> None:
        self.observations.append(np.asarray(s, dtype=float).copy())
        self.chained.append(np.asarray(z, dtype=float).copy())
        self.stage.append(stage)
        self.for_fit.append(for_fit)

    def arrays(self, for_fit: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(s, z); with ``for_fit`` only the observations phi is fitted to."""
        s, z = np.array(self.observations), np.array(self.chained)
        if for_fit:
            chosen = np.array(self.for_fit, dtype=bool)
            return s[chosen], z[chosen]
        return s, z

    def count(self, stage: int) -> int:
        return sum(1 for s in self.stage if s == stage)


class ExplorationMethod:
    """Runs both stages on a probe, keeping the equivalent system's state in step."""

    def __init__(self, probe: Probe, config: ExplorationConfig | None = None,
                 report: Callable[[str, int, int], None] | None = None) -> None:
        self.probe = probe
        self.config = config or ExplorationConfig()
        self.z = np.zeros(3)
        self.data = Dataset()
        self.report = report or (lambda stage, done, total: None)
        self.mixing = np.eye(2)
        self.segments: list[tuple[float, float, float]] = []  # physical inputs, in order
        self.recorded_at: list[int] = []  # how many segments preceded each record

    def _move(self, v1: float, v2: float, duration: float) -> None:
        u1, u2 = self.mixing @ np.array([v1, v2])
        self.probe.move(float(u1), float(u2), duration)
        self.segments.append((float(u1), float(u2), duration))

    # -- inputs, applied to both systems -------------------------------------------------
    def apply(self, u1: float, u2: float, duration: float) -> None:
        if duration <= 0:
            return
        self._move(u1, u2, duration)
        self.z = chained_step(self.z, u1, u2, duration)

    def virtual(self, virtual: VirtualInput, amount: float) -> None:
        """u(3) for ``amount`` units of z3: rotate to psi*, drive, rotate back."""
        if amount == 0:
            return
        c = self.config
        self._move(0.0, c.turn, virtual.rotation)
        self._move(np.sign(amount) * c.speed, 0.0, abs(amount) * virtual.drive_per_unit)
        self._move(0.0, -c.turn, virtual.rotation)
        self.z = self.z + np.array([0.0, 0.0, amount])

    def record(self, stage: int, for_fit: bool = True) -> np.ndarray:
        s = self.probe.observe()
        self.data.add(s, self.z, stage, for_fit)
        self.recorded_at.append(len(self.segments))
        return s

    def _replay_chained(self) -> None:
        """Recompute the equivalent system's states in the current input coordinates.

        Only for Stage 1, before any virtual input: those act on z3 alone, not as replayed.
        """
        inverse = np.linalg.inv(self.mixing)
        states, z = [np.zeros(3)], np.zeros(3)
        for u1, u2, duration in self.segments:
            v1, v2 = inverse @ np.array([u1, u2])
            z = chained_step(z, v1, v2, duration)
            states.append(z)
        self.data.chained = [states[k].copy() for k in self.recorded_at]
        self.z = states[-1].copy()

    # -- Stage 1 -------------------------------------------------------------------------
    def stage1(self) -> VirtualInput:
        c = self.config
        # what record() is called for: s0, two slopes and the search; the decoupling's turned
        # start and its two shorter slopes
        total = 1 + 4 * c.jacobian_samples + (2 * c.decouple_samples - 1 if c.decouple else 0)
        s0 = self.record(1)
        j1 = self._slope(c.speed, 0.0, s0) / c.speed
        self.report("stage 1: jacobians", len(self.data.stage), total)
        j2 = self._slope(0.0, c.turn, s0) / c.turn
        self.report("stage 1: jacobians", len(self.data.stage), total)
        if c.decouple:
            j1, j2 = self._decouple(j1, j2)
            self.report("stage 1: decoupling the inputs", len(self.data.stage), total)
        forbidden = np.cross(_unit(j1), _unit(j2))
        if np.linalg.norm(forbidden) < 1e-6:
            raise ValueError("the two inputs move the sensors along one direction:"
                             " no forbidden direction to find")
        forbidden = _unit(forbidden)
        effects, scores = [], []
        for _ in range(c.jacobian_samples):
            self.apply(0.0, c.turn, c.search_step)
            before = self.record(1, for_fit=False)
            self.apply(c.speed, 0.0, c.search_drive)
            after = self.record(1, for_fit=False)
            self.apply(-c.speed, 0.0, c.search_drive)
            effect = (after - before) / (c.speed * c.search_drive)
            effects.append(effect)
            scores.append(abs(float(effect @ forbidden)))
            self.report("stage 1: forbidden direction", len(self.data.stage), total)
        self.apply(0.0, -c.turn, c.search_step * c.jacobian_samples)
        best = _refine_peak(np.array(scores))
        rotation = (best + 1) * c.search_step
        j_psi = _interpolate(np.array(effects), best)
        sideways = abs(float(j_psi @ forbidden))
        if sideways < 1e-9:
            raise ValueError("no rotation gives the drive an effect in the forbidden direction")
        drive_per_unit = self._bracket(np.array(effects) @ forbidden) / sideways / c.speed
        j3 = j_psi * drive_per_unit * c.speed
        return VirtualInput(rotation, drive_per_unit, np.column_stack([j1, j2, j3]), self.mixing)

    def _bracket(self, sideways: np.ndarray) -> float:
        """The forbidden-direction effect of one unit of z3: the Lie bracket [g1, g2].

        In the chained form z3' = z2 z1': a drive after a small rotation h moves z3 at the
        rate h. The sideways effect of the drive after rotations h and 2h (the first two
        candidates of the search) gives its slope at 0 by Richardson's rule; one unit of the
        virtual input must have that effect, so that z3 means what the chained form says,
        whatever the sensors' scales (for H1-H3 this equals det[j1/|j1|, j2/|j2|, j3/|j1|]
        = +-1; for a camera, which sees sideways motion foreshortened, it does not).
        """
        h = self.config.search_step * self.config.turn
        slope = (4 * sideways[0] / h - sideways[1] / (2 * h)) / 3
        return abs(float(slope))

    def _decouple(self, j1: np.ndarray, j2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Find the input mix that turns in place and the one that drives without turning.

        A rotation in place has the same effect wherever the robot points, while a drive's
        effect turns with the robot: measuring both Jacobians again after a rotation gives
        the mix a with a*j1 + j2 unchanged (turning in place). The pure drive is then the mix
        whose effect has no part along that rotation (the sensors' heading axis apart from
        their position axes, as in H1-H3). Returns the Jacobians of the mixed inputs.
        """
        c = self.config
        self.apply(0.0, c.turn, c.decouple_turn)
        turned = self.record(1)
        j1_turned = self._slope(c.speed, 0.0, turned, c.decouple_samples - 1) / c.speed
        j2_turned = self._slope(0.0, c.turn, turned, c.decouple_samples - 1) / c.turn
        self.apply(0.0, -c.turn, c.decouple_turn)
        d1, d2 = j1_turned - j1, j2_turned - j2
        a = -float(d1 @ d2) / float(d1 @ d1) if d1 @ d1 > 1e-12 else 0.0
        rotation = a * j1 + j2
        scale = float(j2 @ rotation)
        b = -float(j1 @ rotation) / scale if abs(scale) > 1e-6 * float(j1 @ j1) else 0.0
        a, b = float(np.clip(a, -1, 1)), float(np.clip(b, -1, 1))
        self.mixing = np.array([[1.0, a], [b, 1.0]])
        self._replay_chained()
        return j1 + b * j2, a * j1 + j2

    def _slope(self, u1: float, u2: float, s0: np.ndarray,
               samples_wanted: int | None = None) -> np.ndarray:
        c = self.config
        count = samples_wanted or c.jacobian_samples
        samples = [s0]
        for _ in range(count):
            self.apply(u1, u2, c.jacobian_step)
            samples.append(self.record(1))
        self.apply(-u1, -u2, c.jacobian_step * count)
        times = np.arange(len(samples)) * c.jacobian_step
        values = np.array(samples)
        centred = times - times.mean()
        return centred @ (values - values.mean(axis=0)) / (centred @ centred)

    # -- Stage 2 -------------------------------------------------------------------------
    def stage2(self, virtual: VirtualInput) -> None:
        """Nested sweeps with backtracking; ``order`` says which axis is outermost."""
        c = self.config
        n = c.samples_per_axis
        grid = [np.linspace(-r, r, n) for r in c.ranges]
        total = n**3
        done = 0

        def go(axis: int, delta: float) -> None:
            if axis == 0:
                self.apply(np.sign(delta) * c.speed, 0.0, abs(delta) / c.speed)
            elif axis == 1:
                self.apply(0.0, np.sign(delta) * c.turn, abs(delta) / c.turn)
            else:
                self.virtual(virtual, delta)

        def sweep(level: int) -> None:
            nonlocal done
            if level == 3:
                self.record(2)
                done += 1
                self.report("stage 2: exploring", done, total)
                return
            axis = c.order[level]
            here = 0.0
            for target in grid[axis]:
                go(axis, target - here)
                here = target
                sweep(level + 1)
            go(axis, -here)  # backtrack

        sweep(0)

    def run(self) -> tuple[VirtualInput, Dataset]:
        virtual = self.stage1()
        self.stage2(virtual)
        return virtual, self.data


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v)
    return v / norm if norm > 0 else v


def _refine_peak(scores: np.ndarray) -> float:
    """Index of the maximum, refined by a parabola through its neighbours."""
    k = int(np.argmax(scores))
    if 0 < k < len(scores) - 1:
        left, mid, right = scores[k - 1 : k + 2]
        curvature = left - 2 * mid + right
        if curvature < 0:
            return k + 0.5 * (left - right) / curvature
    return float(k)


def _interpolate(rows: np.ndarray, index: float) -> np.ndarray:
    low = int(np.floor(index))
    high = min(low + 1, len(rows) - 1)
    weight = index - low
    return (1 - weight) * rows[low] + weight * rows[high]
