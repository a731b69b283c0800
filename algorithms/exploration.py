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

import numpy as np
from pydantic import BaseModel, ConfigDict

from .time_axis import Probe, chained_step


class ExplorationConfig(BaseModel):
    """The exploration's settings; the Explorer component's attributes extend this model."""

    model_config = ConfigDict(extra="forbid")
    speed: float = 1.0  # |u1| while exploring
    turn: float = 1.0  # |u2| while exploring
    jacobian_samples: int = 9  # per axis, Stage 1
    jacobian_step: float = 0.02  # s of input between Jacobian samples
    search_step: float = np.pi / 9  # s of rotation between candidate directions
    search_drive: float = 0.3  # s of driving to measure each candidate (centred on it)
    samples_per_axis: int = 5  # Stage 2
    ranges: tuple[float, float, float] = (2.25, 1.2, 2.0)  # z1 (drive), z2 (turn), z3 (virtual)
    order: tuple[int, int, int] = (2, 0, 1)  # outermost first: virtual, drive, turn
    decouple: bool = True  # find the input mix that drives without turning and turns in place
    # the smallest moves the robot makes exactly (u1 times s, u2 times s; from its driver):
    # every move is scaled to a whole number of them. None: any size
    resolution: tuple[float, float] | None = None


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

    def exact(self, v1: float, v2: float, duration: float) -> float:
        """The duration nearest ``duration`` (at least one step) whose move is a whole number
        of the robot's smallest exact moves on its leading axis: what the robot then makes
        is what the equivalent system is given. Unchanged without a resolution."""
        resolution = self.config.resolution
        if resolution is None or duration <= 0:
            return duration
        u = np.abs(self.mixing @ np.array([v1, v2]))
        steps = [(ui * duration / r, ui / r) for ui, r in zip(u, resolution, strict=True)
                 if r > 0 and ui > 0]
        if not steps:
            return duration
        count, per_second = max(steps)
        return max(1, round(count)) / per_second

    # -- inputs, applied to both systems -------------------------------------------------
    def apply(self, u1: float, u2: float, duration: float) -> None:
        duration = self.exact(u1, u2, duration)
        if duration <= 0:
            return
        self._move(u1, u2, duration)
        self.z = chained_step(self.z, u1, u2, duration)

    def virtual(self, virtual: VirtualInput, amount: float) -> None:
        """u(3) for ``amount`` units of z3: rotate to psi*, drive, rotate back."""
        if amount == 0:
            return
        c = self.config
        rotation = self.exact(0.0, c.turn, virtual.rotation)
        drive = self.exact(c.speed, 0.0, abs(amount) * virtual.drive_per_unit)
        self._move(0.0, c.turn, rotation)
        self._move(np.sign(amount) * c.speed, 0.0, drive)
        self._move(0.0, -c.turn, rotation)
        self.z = self.z + np.array([0.0, 0.0, np.sign(amount) * drive / virtual.drive_per_unit])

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
        total = 1 + 4 * c.jacobian_samples  # s0, two slopes and the search
        s0 = self.record(1)
        j1 = self._slope(c.speed, 0.0, s0) / c.speed
        self.report("stage 1: jacobians", len(self.data.stage), total)
        j2 = self._slope(0.0, c.turn, s0) / c.turn
        self.report("stage 1: jacobians", len(self.data.stage), total)
        forbidden = np.cross(_unit(j1), _unit(j2))
        if np.linalg.norm(forbidden) < 1e-6:
            raise ValueError("the two inputs move the sensors along one direction:"
                             " no forbidden direction to find")
        forbidden = _unit(forbidden)
        # at each heading the drive's effect, centred on the spot (half a drive back, a
        # drive forward, half back); the spot's own reading is the mean of the two ends
        effects, secants, here = [], [], s0
        search_step = self.exact(0.0, c.turn, c.search_step)
        half = self.exact(c.speed, 0.0, c.search_drive / 2)
        for _ in range(c.jacobian_samples):
            self.apply(0.0, c.turn, search_step)
            self.apply(-c.speed, 0.0, half)
            before = self.record(1, for_fit=False)
            self.apply(c.speed, 0.0, 2 * half)
            after = self.record(1, for_fit=False)
            self.apply(-c.speed, 0.0, half)
            effects.append((after - before) / (c.speed * 2 * half))
            spot = (before + after) / 2
            secants.append((spot - here) / (c.turn * search_step))
            here = spot
            self.report("stage 1: forbidden direction", len(self.data.stage), total)
        self.apply(0.0, -c.turn, search_step * c.jacobian_samples)
        headings = np.vstack([j1, effects])  # the drive's effect at heading 0, then each
        if c.decouple:
            fitted, speedup = self._decouple(headings, j2, np.array(secants))
            j1, j2 = fitted.along, j2 + self.mixing[0, 1] * j1
        else:
            fitted, speedup = fit_sweep(headings), 1.0
        # psi*: the heading at which the drive moves the sensors most across the plane of the
        # two inputs' effects; the bracket: how fast that part grows with the rotation (one
        # unit of the virtual input must have the effect the chained form gives it)
        across_p, across_q = float(fitted.along @ forbidden), float(fitted.across @ forbidden)
        peak = float(np.arctan2(across_q, across_p)) % np.pi
        turned_per_input = fitted.step * speedup / (search_step * c.turn)  # rad per u2 s
        rotation = peak / turned_per_input / c.turn
        j_psi = fitted.along * np.cos(peak) + fitted.across * np.sin(peak)
        sideways = abs(float(j_psi @ forbidden))
        if sideways < 1e-9 or rotation <= 0:
            raise ValueError("no rotation gives the drive an effect in the forbidden direction")
        drive_per_unit = abs(across_q) * turned_per_input / sideways / c.speed
        j3 = j_psi * drive_per_unit * c.speed
        return VirtualInput(rotation, drive_per_unit, np.column_stack([j1, j2, j3]), self.mixing)

    def _decouple(self, headings: np.ndarray, j2: np.ndarray,
                  secants: np.ndarray) -> tuple[Sweep, float]:
        """Find the input mix that drives without turning and the one that turns in place,
        from the search alone; returns the pure drive's sweep and how much faster the pure
        turn rotates than the turn input (1 - a b).

        Over the search's headings a pure drive's effect turns with the robot (``Sweep``: a
        cos and sin over the heading), a pure rotation's stays along one direction (its size
        may change where a sensor is not linear in the heading). The drive's measured effect
        is its translation plus beta times the turn's rotation; the turn's, measured from
        heading to heading, its rotation plus gamma times the drive's translation. Both are
        fitted in turn (a few rounds), with no sensor axis assumed to be the heading: where
        heading mixes into position sensors the two effects are not orthogonal, and only how
        they change over headings tells them apart. Then (1, -beta) drives straight and
        (-gamma, 1) turns in place.
        """
        gamma = 0.0
        rotating = _turn_at_headings(j2, secants)
        for _ in range(3):
            fitted = fit_sweep(headings, rotating)
            middles = (np.arange(1, len(secants) + 1) - 0.5) * fitted.step
            translation = (np.outer(np.cos(middles), fitted.along)
                           + np.outer(np.sin(middles), fitted.across))
            gamma = _translation_share(secants, translation)
            rotating = _turn_at_headings(j2 - gamma * fitted.along, secants - gamma * translation)
        a, b = -gamma, -fitted.share
        speedup = 1.0 - a * b
        if abs(speedup) < 1e-3:
            raise ValueError("the inputs' mix found is singular: no pure drive and pure turn")
        self.mixing = np.array([[1.0, a], [b, 1.0]])
        self._replay_chained()
        return Sweep(fitted.step, speedup * fitted.along, speedup * fitted.across, 0.0), speedup

    def _slope(self, u1: float, u2: float, s0: np.ndarray,
               samples_wanted: int | None = None) -> np.ndarray:
        c = self.config
        count = samples_wanted or c.jacobian_samples
        step = self.exact(u1, u2, c.jacobian_step)
        samples = [s0]
        for _ in range(count):
            self.apply(u1, u2, step)
            samples.append(self.record(1))
        self.apply(-u1, -u2, step * count)
        times = np.arange(len(samples)) * step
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


@dataclass
class Sweep:
    """The drive's effect over the search's headings: along cos(k step) + across
    sin(k step) at the k-th, plus share times the turn's effect there."""

    step: float  # rad the robot turns per search step
    along: np.ndarray  # the effect at heading 0, the turn's part apart
    across: np.ndarray  # its rate of change with the heading, per rad
    share: float  # of the turn in the drive


def fit_sweep(effects: np.ndarray, turns: np.ndarray | None = None,
              steps: int = 360) -> Sweep:
    """The least-squares ``Sweep`` of effects (N, d) at headings 0, step, 2 step, ... (with
    ``turns``, the turn's effects at the same headings, its share too), over steps up to
    pi / 2. Every heading counts, so the bracket and psi* come from all of them, not from a
    difference of two noisy neighbours."""
    count, dims = effects.shape
    k = np.arange(count, dtype=float)
    target = effects.reshape(-1)
    best: tuple[float, float, np.ndarray] = (np.inf, 0.0, np.zeros(0))
    for step in np.linspace(np.pi / 2 / steps, np.pi / 2, steps):
        columns = []
        for wave in (np.cos(k * step), np.sin(k * step)):
            for dim in range(dims):
                column = np.zeros((count, dims))
                column[:, dim] = wave
                columns.append(column.reshape(-1))
        if turns is not None:
            columns.append(turns.reshape(-1))
        basis = np.column_stack(columns)
        coefficients, *_ = np.linalg.lstsq(basis, target, rcond=None)
        residual = float(np.sum((basis @ coefficients - target) ** 2))
        if residual < best[0]:
            best = (residual, float(step), coefficients)
    _, step, coefficients = best
    share = float(coefficients[2 * dims]) if turns is not None else 0.0
    return Sweep(step, coefficients[:dims], coefficients[dims:2 * dims], share)


def _translation_share(secants: np.ndarray, translation: np.ndarray) -> float:
    """gamma in secants[k] = gamma translation[k] + lambda_k w: what is left once gamma of
    the drive's translation is taken out is a rotation, along one direction w (the least
    of the rank-1 residual, over gamma)."""
    def rank1_residual(gamma: float) -> float:
        values = np.linalg.svd(secants - gamma * translation, compute_uv=False)
        return float(np.sum(values[1:] ** 2))

    scale = float(np.linalg.norm(secants)) / max(float(np.linalg.norm(translation)), 1e-12)
    grid = np.linspace(-scale, scale, 401)
    gamma = float(grid[np.argmin([rank1_residual(g) for g in grid])])
    width = grid[1] - grid[0]
    for _ in range(30):  # refine around the best of the grid
        low, high = gamma - width, gamma + width
        gamma = min(np.linspace(low, high, 11), key=rank1_residual)
        width /= 5
    return float(gamma)


def _turn_at_headings(j_turn: np.ndarray, secants: np.ndarray) -> np.ndarray:
    """The turn's effect at heading 0 and at each heading of the search, from the secants
    between them (the mean of those on either side; the last one's own)."""
    around = np.vstack([j_turn, secants])
    return np.vstack([j_turn, (around[1:-1] + around[2:]) / 2, around[-1]])


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v)
    return v / norm if norm > 0 else v
