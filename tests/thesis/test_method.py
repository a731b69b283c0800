"""The thesis method as plain code: Jacobians, virtual input, RBF fit, time-axis control."""

from __future__ import annotations

import numpy as np
import pytest

from zccm.algorithms.exploration import (
    Dataset,
    ExplorationConfig,
    ExplorationMethod,
    fit_sweep,
)
from zccm.algorithms.rbf import RbfMap, fit, fit_errors
from zccm.algorithms.time_axis import Approach, TimeAxisLaw, chained_step, drive_to_origin
from zccm.sim.kinematics import MOBILESIM_LIMITS, PIONEER_LIMITS, DriveModel, Robot, arc
from zccm.sim.sensors import SensorMapError, SensorModel


class DirectProbe:
    """A probe straight onto a simulated robot: what the Explorer component does over Zenoh."""

    def __init__(self, robot: Robot, sensors: SensorModel) -> None:
        self.robot, self.sensors = robot, sensors

    def move(self, u1: float, u2: float, duration: float) -> None:
        steps = max(1, int(np.ceil(duration / 0.01)))
        for _ in range(steps):
            self.robot.step(u1, u2, duration / steps)

    def observe(self) -> np.ndarray:
        return self.sensors(self.robot.pose)


def explore(spec: str, **config: object) -> tuple[ExplorationMethod, DirectProbe]:
    probe = DirectProbe(Robot(DriveModel()), SensorModel(spec))
    explorer = ExplorationMethod(probe, ExplorationConfig(**config))  # type: ignore[arg-type]
    return explorer, probe


def test_arcs_are_exact() -> None:
    pose = np.array([0.0, 0.0, 0.0])
    quarter = arc(pose, 1.0, np.pi / 2, 1.0)  # a quarter circle of radius 2/pi
    assert np.allclose(quarter, [2 / np.pi, 2 / np.pi, np.pi / 2])
    robot = Robot()
    for _ in range(100):
        robot.step(1.0, np.pi / 2, 0.01)
    assert np.allclose(robot.pose, quarter)


def test_wheel_ratio_leaks_into_every_axis() -> None:
    model = DriveModel(axle=2.0, wheel_radius_ratio=1.5)
    assert model.body_velocity(1.0, 0.0) == pytest.approx((1.25, 0.25))  # slide 39, L = 2
    assert model.body_velocity(0.0, 1.0) == pytest.approx((0.25, 1.25))
    mobilesim = DriveModel(max_speed=MOBILESIM_LIMITS[0], max_turn_rate=MOBILESIM_LIMITS[1])
    assert mobilesim.body_velocity(3.0, -5.0) == (1.0, -1.74)
    pioneer = DriveModel(max_speed=PIONEER_LIMITS[0], max_turn_rate=PIONEER_LIMITS[1])
    assert pioneer.body_velocity(3.0, -9.0) == pytest.approx((1.2, -np.radians(300)))


def test_sensor_maps_and_their_errors() -> None:
    q = np.array([0.1, 0.2, 0.3])
    assert np.allclose(SensorModel("H2")(q), [np.sinh(0.2), np.exp(0.1), np.arctan(0.3)])
    assert np.allclose(SensorModel("[x + exp(y), exp(x) - y, theta**3]")(q), SensorModel("H3")(q))
    with pytest.raises(SensorMapError, match="unknown name 'z' at column 8"):
        SensorModel("[x, y, z]")
    with pytest.raises(SensorMapError, match=r"'theta\.real' at column 8 is not allowed"):
        SensorModel("[x, y, theta.real]")
    with pytest.raises(SensorMapError, match="three expressions"):
        SensorModel("[x, y]")


@pytest.mark.parametrize("spec", ["H1", "H2"])
def test_jacobians_match_the_analytic_jacobian(spec: str) -> None:
    explorer, _ = explore(spec, decouple=False)  # the slopes themselves, not the sweep's
    virtual = explorer.stage1()
    j1, j2, _ = virtual.jacobians.T
    # The estimate is a slope over its excursion, so compare at the excursion's middle:
    # dH/dq . F(q) e_i with F = [e1, e3] at heading 0.
    middle = explorer.config.jacobian_samples * explorer.config.jacobian_step / 2
    sensors = SensorModel(spec)
    assert np.allclose(j1, sensors.jacobian(np.array([middle, 0, 0]))[:, 0], atol=5e-3)
    assert np.allclose(j2, sensors.jacobian(np.array([0, 0, middle]))[:, 2], atol=5e-3)
    if spec == "H1":
        assert np.allclose(j1, [1, 0, 0], atol=1e-3) and np.allclose(j2, [0, 0, 1], atol=1e-3)


def test_the_virtual_input_moves_mostly_in_the_forbidden_direction() -> None:
    explorer, probe = explore("H1")
    virtual = explorer.stage1()
    assert virtual.rotation == pytest.approx(np.pi / 2, abs=0.02)
    before = probe.robot.pose.copy()
    explorer.virtual(virtual, 0.5)
    moved = probe.robot.pose - before
    assert abs(moved[1]) > 0.49 and abs(moved[0]) < 0.02 and abs(moved[2]) < 1e-9
    jacobians = virtual.jacobians
    unit = jacobians / np.linalg.norm(jacobians[:, 0])
    assert abs(np.linalg.det(unit)) == pytest.approx(1.0, abs=0.02)


def test_exploration_backtracks_to_its_origin() -> None:
    explorer, probe = explore("H2")
    _, data = explorer.run()
    assert np.allclose(probe.robot.pose, 0.0, atol=1e-9)
    assert data.count(2) == 125 and data.count(1) + data.count(2) <= 179


def test_rbf_recovers_a_known_smooth_map() -> None:
    rng = np.random.default_rng(1)
    s = rng.uniform(-2, 2, (300, 3))

    def truth(v: np.ndarray) -> np.ndarray:
        return np.stack([np.sin(v[:, 0]) + v[:, 1], v[:, 1] * v[:, 2] / 4,
                         np.exp(v[:, 2] / 3)], axis=1)

    model = fit(s, truth(s))
    held_out = rng.uniform(-1.8, 1.8, (200, 3))
    assert np.abs(model(held_out) - truth(held_out)).max() < 0.05
    assert fit_errors(model, s, truth(s))[0] < 0.05


def test_a_map_survives_saving(tmp_path) -> None:
    rng = np.random.default_rng(2)
    s = rng.uniform(-1, 1, (50, 3))
    model = fit(s, s**2)
    model.save(tmp_path / "map.json")
    loaded = RbfMap.load(tmp_path / "map.json")
    assert np.allclose(loaded(s), model(s))
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(ValueError, match="not a zccm RBF map"):
        RbfMap.load(tmp_path / "bad.json")


def test_time_axis_law_on_the_exact_chained_system() -> None:
    law = TimeAxisLaw(poles=(-5.0, -5.0))
    x, y, theta = -2.0, 0.5, np.pi / 4
    z = np.array([x, np.tan(theta), y])  # the unicycle's chained coordinates
    dt, t = 1e-4, 0.0
    worst = 0.0
    while t < 1.5:
        u1, u2 = law(z)
        assert u1 == 1.0  # tau < 0 all along: drive forwards
        z = chained_step(z, u1, u2, dt)
        t += dt
        worst = max(worst, abs(z[2] - (0.5 + 3.5 * t) * np.exp(-5 * t)))
    assert worst < 1e-3


def drive_home(probe: DirectProbe, data: Dataset) -> float:
    """phi fitted to the exploration (within the thesis's fit), then the control run from
    H1's start: how far from the origin it ends."""
    s, z = data.arrays(for_fit=True)
    model = fit(s, z)
    assert fit_errors(model, s, z)[0] <= 0.014
    probe.robot.teleport(np.array([-2.0, 0.5, np.pi / 4]))
    assert drive_to_origin(probe, model, TimeAxisLaw(), np.eye(2))
    return float(np.hypot(*probe.robot.pose[:2]))


def test_h1_end_to_end_without_zenoh() -> None:
    explorer, probe = explore("H1")
    _, data = explorer.run()
    assert drive_home(probe, data) <= 0.0114


def test_decoupling_finds_the_input_mix_of_unequal_wheels() -> None:
    model = DriveModel(axle=2.0, wheel_radius_ratio=1.5)  # slide 39's matrix
    probe = DirectProbe(Robot(model), SensorModel("H1"))
    explorer = ExplorationMethod(probe, ExplorationConfig(decouple=True))
    virtual, data = explorer.run()
    # turning in place needs v = 0: a = -(R-1)/(R+1) = -0.2; driving straight: b = -0.2
    assert virtual.mixing[0, 1] == pytest.approx(-0.2, abs=0.03)
    assert virtual.mixing[1, 0] == pytest.approx(-0.2, abs=0.03)
    assert len(data.stage) <= 179
    s, z = data.arrays(for_fit=True)
    phi = fit(s, z)
    probe.robot.teleport(np.array([-2.0, 0.5, np.pi / 4]))
    assert drive_to_origin(probe, phi, TimeAxisLaw(), virtual.mixing)
    assert np.hypot(*probe.robot.pose[:2]) < 0.01


def control(probe: DirectProbe, phi: RbfMap, mixing: np.ndarray,
            start: tuple[float, float, float] = (-2.0, 0.5, np.pi / 4)) -> float:
    """The controller's law on the probe from ``start``: the final distance to the origin."""
    probe.robot.teleport(np.array(start))
    approach = Approach(TimeAxisLaw(heading_limit=1.2), 1.2)
    for _ in range(3000):
        chained = phi(probe.observe())
        drive, turn = approach(chained)
        u1, u2 = mixing @ np.array([drive, turn])
        if approach.phase == "converge" and abs(chained[0]) < 0.02:
            probe.move(u1, u2, abs(chained[0]))
            break
        probe.move(u1, u2, 0.01)
    return float(np.hypot(*probe.robot.pose[:2]))


MIXED_HEADING = "[x, y + 0.3*sin(x), theta + 0.3*sin(x)]"  # the map
OWN_MAPS = ["[x + 0.2*theta, y - 0.1*x*theta, theta + 0.2*y]",
            "[x + 0.1*y**2, y + 0.2*sin(theta), theta - 0.2*x]"]


@pytest.mark.parametrize("spec", ["H1", MIXED_HEADING, *OWN_MAPS])
@pytest.mark.parametrize("ratio", [1.0, 1.5, 1.8])
def test_unequal_wheels_are_decoupled_by_default_on_maps_that_mix_heading_in(
        spec: str, ratio: float) -> None:
    """No flag and no heading axis: the pure drive and the pure turn found from the search,
    on a P3-DX's axle (b is -2 (R-1) / ((R+1) axle) rad/s per m/s: -1.21 and -1.73)."""
    model = DriveModel(wheel_radius_ratio=ratio)
    probe = DirectProbe(Robot(model), SensorModel(spec))
    virtual, data = ExplorationMethod(probe).run()
    expected_b = -2 * (ratio - 1) / ((ratio + 1) * model.axle)
    assert virtual.mixing[1, 0] == pytest.approx(expected_b, abs=0.05)
    assert len(data.stage) <= 179
    phi = fit(*data.arrays(for_fit=True))
    assert control(probe, phi, virtual.mixing) < 0.05


class NoisyProbe(DirectProbe):
    """1 % noise on every reading, relative to max(|s_i|, 1), as SensorMap adds it."""

    def __init__(self, robot: Robot, sensors: SensorModel, seed: int) -> None:
        super().__init__(robot, sensors)
        self.rng = np.random.default_rng(seed)

    def observe(self) -> np.ndarray:
        s = super().observe()
        return s + self.rng.normal(0, 0.01, 3) * np.maximum(np.abs(s), 1.0)


@pytest.mark.parametrize(("spec", "needed"), [("H1", 9), ("H2", 8)])
def test_one_percent_sensor_noise_does_not_break_stage_1(spec: str, needed: int) -> None:
    """Ten seeds: the bracket and psi* from a fit over every heading of the search, drives
    centred on each heading, and the map's smoothing chosen by leave-one-out."""
    distances = []
    for seed in range(10):
        probe = NoisyProbe(Robot(DriveModel()), SensorModel(spec), seed)
        virtual, data = ExplorationMethod(probe).run()
        distances.append(control(probe, fit(*data.arrays(for_fit=True)), virtual.mixing))
    assert sum(d < 0.05 for d in distances) >= needed, distances


def test_the_sweep_fit_recovers_its_sinusoid_and_the_turns_share() -> None:
    k = np.arange(10)
    step, along, across, share = 0.3, np.array([1.0, 0.2, 0.0]), np.array([0.0, 0.9, 0.3]), 0.4
    turns = np.outer(1 / (1 + (k * step) ** 2), [0.1, 0.0, 1.0])  # one direction, shrinking
    effects = np.outer(np.cos(k * step), along) + np.outer(np.sin(k * step), across)
    fitted = fit_sweep(effects + share * turns, turns)
    assert fitted.step == pytest.approx(step, abs=0.005)
    assert fitted.share == pytest.approx(share, abs=0.01)
    assert np.allclose(fitted.along, along, atol=0.01)
    assert np.allclose(fitted.across, across, atol=0.01)


def test_the_map_smooths_as_much_as_its_observations_are_noisy() -> None:
    """More kernels than observations: a fixed small lambda fits the noise as if it were the
    map; the leave-one-out choice does not, and is no worse on clean observations."""
    rng = np.random.default_rng(3)
    s = rng.uniform(-1, 1, (150, 3))
    z = np.column_stack([s[:, 0], np.sin(s[:, 1]), s[:, 2] ** 2])
    grid = rng.uniform(-0.8, 0.8, (200, 3))
    truth = np.column_stack([grid[:, 0], np.sin(grid[:, 1]), grid[:, 2] ** 2])

    def worst(observed: np.ndarray, regularisation: float | None) -> float:
        return float(np.abs(fit(observed, z, regularisation=regularisation)(grid) - truth).max())

    noisy = s + rng.normal(0, 0.02, s.shape)
    assert worst(s, None) <= worst(s, 1e-6)
    assert worst(noisy, None) < worst(noisy, 1e-6) / 3


def circle_starts(radius: float = 2.0, count: int = 8) -> list[np.ndarray]:
    starts = []
    for k in range(count):
        angle = 2 * np.pi * k / count
        x, y = radius * np.cos(angle), radius * np.sin(angle)
        heading = np.arctan2(-y, -x) + (np.pi / 4 if k % 2 == 0 else -np.pi / 4)
        starts.append(np.array([x, y, np.arctan2(np.sin(heading), np.cos(heading))]))
    return starts


@pytest.mark.parametrize("spec", ["H1", "H2", "H3"])
def test_approach_reaches_the_origin_from_every_start_on_a_circle(spec: str) -> None:
    """Two start on tau = 0, four face away from the chart; on H2 and H3 the chart is coarse
    between the explored drives, so some starts arrive unsettled or settle past them."""
    explorer, probe = explore(spec)
    virtual, data = explorer.run()
    phi = fit(*data.arrays(for_fit=True))
    distances = [control(probe, phi, virtual.mixing, tuple(start)) for start in circle_starts()]
    assert max(distances) < (0.01 if spec == "H1" else 0.05), distances


def run_chained(approach: Approach, z: np.ndarray, steps: int = 3000) -> tuple[np.ndarray, float]:
    """The exact chained system under ``approach``: (final z, largest |tau| on the way)."""
    widest = abs(z[0])
    for _ in range(steps):
        u1, u2 = approach(z)
        if approach.phase == "converge" and abs(z[0]) < 0.01:
            return chained_step(z, u1, u2, abs(z[0])), widest
        z = chained_step(z, u1, u2, 0.01)
        widest = max(widest, abs(z[0]))
    return z, widest


def test_settling_turns_back_before_leaving_the_explored_drive() -> None:
    """From tau = 0 with zeta3 at the edge of the chart, settling would drive 3 m on."""
    approach = Approach(tau_limit=1.5)
    z, widest = run_chained(approach, np.array([0.0, 0.0, 1.9]))
    assert widest < 1.5 + 0.02
    assert abs(z[2]) < 0.005 and abs(z[1]) < 0.02


def test_a_run_that_arrives_unsettled_goes_back_to_settle_once() -> None:
    approach = Approach(phase="converge")  # as a chart that read tau far too large leaves it
    z, _ = run_chained(approach, np.array([-0.4, 0.0, 0.5]))
    assert approach.retries == 0
    assert abs(z[2]) < 0.005 and abs(z[1]) < 0.02


def test_the_plain_law_has_no_room_from_tau_zero() -> None:
    law = TimeAxisLaw(heading_limit=1.0)
    assert law.distance_needed(np.array([0.0, 0.0, 2.0]), 0.002) > 2.0
    assert law.distance_needed(np.array([-2.0, 0.785, 0.5]), 0.002) < 2.0


@pytest.mark.parametrize("decouple", [False, True])
def test_stage_1_progress_ends_at_its_total(decouple: bool) -> None:
    reports: list[tuple[str, int, int]] = []
    probe = DirectProbe(Robot(DriveModel()), SensorModel("H1"))
    method = ExplorationMethod(probe, ExplorationConfig(decouple=decouple),
                               report=lambda text, done, total: reports.append((text, done, total)))
    method.stage1()
    assert all(done <= total for _, done, total in reports)
    _, done, total = reports[-1]
    assert done == total == len(method.data.stage)


class SteppedProbe(DirectProbe):
    """A robot that moves in whole steps (a unit for a cycle: 0.1 mm and 0.1 degree at
    100 ms), as a Pioneer's firmware does: each move's travel rounded to them."""

    STEPS = (1e-4, np.radians(0.1))

    def __init__(self, robot: Robot, sensors: SensorModel) -> None:
        super().__init__(robot, sensors)
        self.rounded: list[float] = []  # of each move, in steps, on its leading axis

    def move(self, u1: float, u2: float, duration: float) -> None:
        steps = [abs(u) * duration / r for u, r in zip((u1, u2), self.STEPS, strict=True)]
        lead = int(np.argmax(steps))
        self.rounded.append(abs(steps[lead] - round(steps[lead])))
        super().move(u1, u2, round(steps[lead]) / steps[lead] * duration)


def test_told_the_robots_steps_the_method_asks_only_for_whole_ones() -> None:
    probe = SteppedProbe(Robot(DriveModel()), SensorModel("H1"))
    explorer = ExplorationMethod(probe, ExplorationConfig(resolution=SteppedProbe.STEPS))
    _, data = explorer.run()
    assert max(probe.rounded) < 1e-6  # nothing the robot rounds
    jacobian_turn = explorer.segments[10]  # Stage 1's turn probes: 1.1 degrees, not 1.146
    assert abs(jacobian_turn[1]) * jacobian_turn[2] == pytest.approx(np.radians(1.1))
    assert drive_home(probe, data) <= 0.02
