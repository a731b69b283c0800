"""Seed 003: reduction and adaptive control of nonholonomic robots with an unknown model.

The method (its Algorithms 1 and 3), in three parts that know nothing of Zenoh:

1. **Plan in the flat outputs** (x, y): the path y(x) a fifth-order polynomial in x to the
   start's and the goal's heading and curvature, walked by x(t), a fifth-order polynomial in
   t from rest to rest (``FlatPath``). Every configuration follows from the flat outputs:
   theta = atan y'(x), and the curvature y'' / (1 + y'^2)^(3/2) gives the steering.
2. **The reducing outputs' desired trajectory** x2d(t) from the plan (``TwoWheelPlan``,
   ``VehiclePlan``): the configuration coordinates whose dynamics are fully actuated once
   the rolling constraints are taken out, the rest following through the kinematic map.
3. **Track x2d without the model or any rate** (``AdaptiveTracker``, eqs. 9 and 10):
   F = A x2d'' + B x2d' + f + k1 gamma^2 w + k2 gamma^2 e, with e = x2d - x2, a filtered
   error w' = -2 gamma w + gamma^2 e' in place of the velocity, and feedforward gains
   updated by f' = -sigma f + beta q, A' = -sigma A + beta q x2d''^T,
   B' = -sigma B + beta q x2d'^T, q = e' + (k2 / k1) e. Each law is integrated by parts so
   that it takes e and the plan, never e': the gains are exactly the seed's and no
   derivative of a measurement is taken.

And for an uncertain kinematic parameter (Algorithm 3), ``ParameterEstimate``: Lemma 3's
update of P in x1' = P g(x, x'), once per trajectory, after which the next trajectory is
planned from where the robot stopped, with the new estimate. That part does use rates
(differences of the configuration over a sample), as the seed says it must.

Where the seed is silent or its printed text is damaged (docs/baselines.md, "Seed 003"):
the filtered error q = e' + (k2/k1) e; the reducing outputs (x, theta) for the two wheel
robot and (s, phi) for the three wheel vehicle, s the rear wheel's travel; the plan's
duration.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zccm.sim.dynamics import ThreeWheelVehicle, TwoWheelRobot

Vector = np.ndarray
DIFF_STEP = 1e-3  # s: the plan's derivatives in time are taken on its exact curve
NODES, WEIGHTS = np.polynomial.legendre.leggauss(24)  # the path's length, exactly enough
LENGTH_DEGREE = 40  # of the Chebyshev series that holds it
STEEPEST = math.tan(math.radians(80))  # a path any steeper is refused: see FlatPath
ORIGIN = np.zeros(4)  # (x, y, theta, phi): the seed's goal
STEERING = math.radians(80)  # the steering a vehicle's plan may ask for, short of 90


class Polynomial:
    """A polynomial of a float, by Horner's rule: numpy's own is slow on one value, and the
    plans are read five times a sample."""

    def __init__(self, coefficients: Vector) -> None:
        self.coefficients = np.asarray(coefficients, dtype=float)
        self._reversed = [float(c) for c in self.coefficients[::-1]]

    def __call__(self, x: float) -> float:
        value = 0.0
        for c in self._reversed:
            value = value * x + c
        return value

    def at(self, xs: Vector) -> Vector:
        return np.polynomial.polynomial.polyval(xs, self.coefficients)

    def deriv(self, order: int = 1) -> Polynomial:
        return Polynomial(np.polynomial.polynomial.polyder(self.coefficients, order))


def quintic(start: tuple[float, float, float], end: tuple[float, float, float],
            span: float) -> Polynomial:
    """The fifth-order polynomial p on [0, span] with (p, p', p'') given at both ends."""
    rows, values = [], []
    for at, (p, dp, ddp) in ((0.0, start), (span, end)):
        rows += [[at ** k for k in range(6)],
                 [k * at ** (k - 1) if k else 0.0 for k in range(6)],
                 [k * (k - 1) * at ** (k - 2) if k > 1 else 0.0 for k in range(6)]]
        values += [p, dp, ddp]
    return Polynomial(np.linalg.solve(np.array(rows), np.array(values)))


@dataclass
class FlatPath:
    """y = path(x) from the start's x to the goal's, walked by x(t) from rest to rest in
    ``duration``. Both headings must point along +x within 90 degrees (y a function of x);
    a goal behind the robot is reached backing up."""

    start: Vector  # (x, y, theta)
    goal: Vector
    duration: float
    start_curvature: float = 0.0
    goal_curvature: float = 0.0

    def __post_init__(self) -> None:
        (x0, y0, th0), (x1, y1, th1) = self.start, self.goal
        if abs(x1 - x0) < 1e-6:
            raise ValueError("the flat path needs the goal at another x than the start")
        if min(math.cos(th0), math.cos(th1)) < 1e-3:
            raise ValueError("the flat path needs both headings within 90 degrees of +x")
        # y as a polynomial in u = x - x0; y'' = kappa (1 + y'^2)^(3/2)
        slopes = (math.tan(th0), math.tan(th1))
        second = [k * (1 + s * s) ** 1.5 for k, s in zip(
            (self.start_curvature, self.goal_curvature), slopes, strict=True)]
        self.x0, self.span = float(x0), float(x1 - x0)
        self.y = quintic((y0, slopes[0], second[0]), (y1, slopes[1], second[1]), self.span)
        self.u = quintic((0.0, 0.0, 0.0), (self.span, 0.0, 0.0), self.duration)
        self.dy, self.ddy = self.y.deriv(), self.y.deriv(2)
        steepest = float(np.abs(self.dy.at(np.linspace(0.0, self.span, 201))).max())
        if steepest > STEEPEST:  # too close in x for its offset in y: a near-U-turn
            raise ValueError(f"no flat path from {np.round(self.start, 3).tolist()} to the"
                             f" goal: it would turn {math.degrees(math.atan(steepest)):.0f}"
                             " degrees off the goal's heading")
        # the travel from the start to u, as a Chebyshev series fitted to its quadratures:
        # the integrand is smooth, so the series is exact to rounding
        fit = np.polynomial.chebyshev.chebpts2(LENGTH_DEGREE + 1)
        at = (fit + 1) * self.span / 2
        travel = [u / 2 * WEIGHTS @ np.sqrt(1 + self.dy.at((NODES + 1) * u / 2) ** 2)
                  for u in at]
        self.length = np.polynomial.Chebyshev.fit(at, travel, LENGTH_DEGREE,
                                                  domain=sorted((0.0, self.span)))

    def x(self, t: float) -> float:
        return self.x0 + float(self.u(min(max(t, 0.0), self.duration)))

    def configuration(self, t: float) -> tuple[float, float, float, float]:
        """(x, y, theta, curvature along the heading) the plan is at, at t."""
        u = self.x(t) - self.x0
        slope = float(self.dy(u))
        return (self.x0 + u, float(self.y(u)), math.atan(slope),
                float(self.ddy(u)) / (1 + slope * slope) ** 1.5)

    def arc_length(self, t: float) -> float:
        """Travel along the heading from the start to where the plan is at t (negative
        backing up)."""
        return float(self.length(self.x(t) - self.x0))


def derivatives(curve: Callable[[float], Vector], t: float) -> tuple[Vector, ...]:
    """(value, first, second, third derivative) of a smooth curve of the plan at t."""
    h = DIFF_STEP
    v = [np.asarray(curve(t + k * h)) for k in (-2, -1, 0, 1, 2)]
    return (v[2], (v[3] - v[1]) / (2 * h), (v[3] - 2 * v[2] + v[1]) / h ** 2,
            (v[4] - 2 * v[3] + 2 * v[1] - v[0]) / (2 * h ** 3))


class TwoWheelPlan:
    """The two wheel robot's reducing outputs x2 = (x, theta); y follows (y' = x' tan
    theta). The torques from the reduced input F: T1 + T2 = F1 cos theta, T1 - T2 = F2."""

    def __init__(self, start: Vector, goal: Vector, duration: float) -> None:
        self.path = FlatPath(np.asarray(start, float), np.asarray(goal, float), duration)
        self.duration = duration

    def reducing(self, t: float) -> Vector:
        x, _, theta, _ = self.path.configuration(t)
        return np.array([x, theta])

    @staticmethod
    def measured(pose: Vector) -> Vector:
        return np.array([pose[0], pose[2]])

    @staticmethod
    def torques(force: Vector, pose: Vector) -> tuple[float, float]:
        total, difference = force[0] * math.cos(pose[2]), force[1]
        return (total + difference) / 2, (total - difference) / 2


class VehiclePlan:
    """The three wheel vehicle's reducing outputs x2 = (s, phi): the rear wheel's travel
    and the steering angle, fully actuated (T = F) at every phi; x, y, theta follow through
    x' = s' cos theta, y' = s' sin theta, theta' = s' tan(phi) / l. The steering comes from
    the plan's curvature through the wheelbase ``length``, the estimate under Algorithm 3.
    The seed's own (theta, phi) loses the drive where the path straightens (phi = 0), which
    every path to a goal with the start's heading crosses."""

    def __init__(self, start: Vector, goal: Vector, duration: float, length: float,
                 travelled: float = 0.0) -> None:
        start = np.asarray(start, float)
        self.path = FlatPath(start[:3], np.asarray(goal, float)[:3], duration,
                             start_curvature=math.tan(start[3]) / length)
        self.duration, self.length, self.travelled = duration, length, travelled
        u = np.linspace(0.0, self.path.span, 201)
        curvature = self.path.ddy.at(u) / (1 + self.path.dy.at(u) ** 2) ** 1.5
        steering = float(np.abs(np.arctan(length * curvature)).max())
        if steering > STEERING:
            raise ValueError(f"no flat path from {np.round(start[:3], 3).tolist()} to the"
                             f" goal: it would steer {math.degrees(steering):.0f} degrees")

    def reducing(self, t: float) -> Vector:
        _, _, _, curvature = self.path.configuration(t)
        s = self.travelled + self.path.arc_length(t)
        return np.array([s, math.atan(self.length * curvature)])


@dataclass
class Gains:
    """Seed 003's, section 3.1, used unchanged for both robots as the seed does."""

    k1: float = 10.0
    k2: float = 20.0
    gamma: float = 5.0
    sigma: float = 0.01
    beta: float = 100.0


@dataclass
class AdaptiveTracker:
    """Eqs. (9) and (10) for r reducing outputs, sampled every ``dt``; all adaptive terms
    zero at the start. Each integrated law is kept as its e-term plus an integral that
    takes no e' (the integration by parts of the module's docstring)."""

    size: int
    dt: float = 0.002
    gains: Gains = field(default_factory=Gains)

    def __post_init__(self) -> None:
        r = self.size
        self.w_rest = np.zeros(r)  # w - gamma^2 e
        self.f_rest = np.zeros(r)  # f - beta q-term in e
        self.A_rest = np.zeros((r, r))
        self.B_rest = np.zeros((r, r))
        self.started = False

    def force(self, error: Vector, desired: tuple[Vector, ...]) -> Vector:
        """F for the tracking error e = x2d - x2 and the plan's (x2d, x2d', x2d'', x2d''')."""
        g = self.gains
        _, d1, d2, d3 = desired
        lam = g.k2 / g.k1
        if not self.started:  # w, f, A, B start at zero: their rests start at minus e-terms
            self.started = True
            self.w_rest = -g.gamma ** 2 * error
            self.f_rest = -g.beta * error
            self.A_rest = -g.beta * np.outer(error, d2)
            self.B_rest = -g.beta * np.outer(error, d1)
        w = self.w_rest + g.gamma ** 2 * error
        f = self.f_rest + g.beta * error
        A = self.A_rest + g.beta * np.outer(error, d2)
        B = self.B_rest + g.beta * np.outer(error, d1)
        force = A @ d2 + B @ d1 + f + g.k1 * g.gamma ** 2 * w + g.k2 * g.gamma ** 2 * error
        dt = self.dt
        self.w_rest = self.w_rest - dt * 2 * g.gamma * w
        self.f_rest = self.f_rest + dt * (-g.sigma * f + g.beta * lam * error)
        self.A_rest = self.A_rest + dt * (-g.sigma * A + g.beta * lam * np.outer(error, d2)
                                          - g.beta * np.outer(error, d3))
        self.B_rest = self.B_rest + dt * (-g.sigma * B + g.beta * lam * np.outer(error, d1)
                                          - g.beta * np.outer(error, d2))
        return force


@dataclass
class ParameterEstimate:
    """Lemma 3: P in x1' = P g, updated once per trajectory of length T by -a/T times the
    integral of E g^T / (1 + |g|^2), E = P-hat g - x1' (one row of P: x1 is a scalar)."""

    value: Vector
    rate: float = 10.0  # a
    _sum: Vector = field(init=False)
    _span: float = 0.0

    def __post_init__(self) -> None:
        self.value = np.atleast_1d(np.asarray(self.value, dtype=float))
        self._sum = np.zeros_like(self.value)

    def observe(self, g: Vector | float, x1_rate: float, dt: float) -> None:
        g = np.atleast_1d(np.asarray(g, dtype=float))
        error = float(self.value @ g) - x1_rate
        self._sum = self._sum + error * g / (1 + float(g @ g)) * dt
        self._span += dt

    def update(self) -> Vector:
        if self._span > 0:
            self.value = self.value - self.rate / self._span * self._sum
        self._sum, self._span = np.zeros_like(self.value), 0.0
        return self.value


def two_wheel_run(start: Vector, goal: Vector = ORIGIN, duration: float = 10.0,
                  settle: float = 2.0, dt: float = 0.002, m: float = 10.0, J: float = 10.0,
                  gains: Gains | None = None) -> dict[str, Vector]:
    """Algorithm 1 on seed 003's two wheel robot: its path and the plan's, sampled every dt."""
    robot = TwoWheelRobot(m=m, J=J)
    robot.place(np.asarray(start, float))
    plan = TwoWheelPlan(start, np.asarray(goal)[:3], duration)
    tracker = AdaptiveTracker(2, dt, gains or Gains())
    steps = round((duration + settle) / dt)
    poses, planned = np.zeros((steps + 1, 3)), np.zeros((steps + 1, 3))
    poses[0], planned[0] = robot.pose, plan.path.configuration(0.0)[:3]
    for k in range(steps):
        t = k * dt
        desired = derivatives(plan.reducing, t)
        pose = robot.pose
        force = tracker.force(desired[0] - plan.measured(pose), desired)
        robot.step(plan.torques(force, pose), dt)
        poses[k + 1], planned[k + 1] = robot.pose, plan.path.configuration(t + dt)[:3]
    return {"t": np.arange(steps + 1) * dt, "pose": poses, "plan": planned}


def vehicle_run(start: Vector, goal: Vector = ORIGIN, length_guess: float = 1.2,
                length: float = 1.0, trajectories: int = 3, tolerance: float = 0.1,
                duration: float = 6.0, settle: float = 2.0, dt: float = 0.002,
                rate: float = 10.0, gains: Gains | None = None) -> dict[str, Any]:
    """Algorithm 3 on seed 003's three wheel vehicle (m = I_f = I_r = 10): plan with the
    estimated wheelbase, track, update the estimate of 1/l from the trajectory, and plan
    again from where the vehicle stopped, until it stops within ``tolerance`` of the goal
    (or no flat path leads there from where it is)."""
    vehicle = ThreeWheelVehicle(length=length)
    vehicle.place(np.asarray(start, float))
    estimate = ParameterEstimate(np.array([1.0 / length_guess]), rate)
    legs: list[dict[str, Any]] = []
    ended = "the trajectories allowed ran out"
    for _ in range(trajectories):
        configuration = vehicle.configuration
        if math.hypot(*(configuration[:2] - np.asarray(goal)[:2])) <= tolerance:
            ended = f"within {tolerance} m of the goal"
            break
        try:
            plan = VehiclePlan(configuration, goal, duration, 1.0 / estimate.value[0],
                               travelled=float(vehicle.state[4]))
        except ValueError as exc:
            ended = str(exc)
            break
        tracker = AdaptiveTracker(2, dt, gains or Gains())
        steps = round((duration + settle) / dt)
        path = np.zeros((steps + 1, 4))
        path[0] = configuration
        for k in range(steps):
            desired = derivatives(plan.reducing, k * dt)
            measured = np.array([vehicle.state[4], vehicle.state[3]])
            before = vehicle.state.copy()
            vehicle.step(tuple(tracker.force(desired[0] - measured, desired)), dt)
            # rates by differences over the sample: Lemma 3 needs them (the seed says so)
            travel_rate = (vehicle.state[4] - before[4]) / dt
            turn_rate = (vehicle.state[2] - before[2]) / dt
            estimate.observe(travel_rate * math.tan(vehicle.state[3]), turn_rate, dt)
            path[k + 1] = vehicle.configuration
        legs.append({"path": path, "length_used": plan.length, "end": vehicle.configuration})
        estimate.update()
    return {"legs": legs, "length_estimate": 1.0 / estimate.value[0], "ended": ended}
