"""The thesis's PPO comparison as a gymnasium environment: steer a robot seen only through s.

No Zenoh, no clock: the robot of ``sim.kinematics`` (wheel ratio and speed limits as there) and
a sensor map of ``sim.sensors`` (with its noise), stepped every ``dt`` of simulated time. As in
the thesis (seed 000, the PPO slides) the forward speed is fixed at u1 = 1, the agent only
steers, and episodes start at (-2, 0.5, pi/4). An episode ends when the robot reaches the goal
line x = 0 (where the time-axis method's tau = 0: what is left of the distance then is the
error) or, with ``both_inputs``, when it comes within ``goal_radius`` of the origin; it is cut
off when the robot leaves the bounds or at the step limit.

Rewards: ``thesis`` is the slides' 100 / ||z|| per step, z the pose (x, y, theta), floored
at 0.01; ``progress`` is the usual dense one, the decrease of the distance to the origin in
the step, so that an episode's return is the start distance less the final one. Leaving the
bounds costs ``OUT_OF_BOUNDS_PENALTY`` in either.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from .kinematics import DriveModel, Robot, arc
from .sensors import SensorModel, add_noise

THESIS_START = (-2.0, 0.5, np.pi / 4)
OUT_OF_BOUNDS_PENALTY = 100.0
REWARDS = ("thesis", "progress")


@dataclass(frozen=True)
class SteeringTask:
    sensor_map: str = "H1"
    start: tuple[float, float, float] = THESIS_START
    start_spread: float = 0.0  # m and rad of uniform noise on the start, per axis
    dt: float = 0.1  # s between observations: about 21 per episode, as the thesis's 2926 / 138
    speed: float = 1.0  # the fixed u1 (m/s); with both_inputs, its limit
    turn_limit: float = 5.0  # rad/s, |u2| at action +-1
    both_inputs: bool = False
    goal_radius: float = 0.05  # m, with both_inputs
    bounds: float = 4.0  # m, |x| and |y|
    max_steps: int = 100
    reward: str = "thesis"
    sensor_noise: float = 0.0
    wheel_radius_ratio: float = 1.0

    def __post_init__(self) -> None:
        if self.reward not in REWARDS:
            raise ValueError(f"reward {self.reward!r}: one of {', '.join(REWARDS)}")


@dataclass
class Outcome:
    """How an episode ended, in the true pose: what the comparison measures."""

    final_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    steps: int = 0
    reason: str = ""

    @property
    def final_distance(self) -> float:
        return float(np.hypot(*self.final_pose[:2]))


class SteeringEnv(gym.Env):
    metadata: dict[str, list[str]] = {"render_modes": []}

    def __init__(self, task: SteeringTask = SteeringTask()) -> None:
        self.task = task
        self.sensors = SensorModel(task.sensor_map)
        self.robot = Robot(DriveModel(wheel_radius_ratio=task.wheel_radius_ratio))
        dims = 2 if task.both_inputs else 1
        self.action_space = gym.spaces.Box(-1.0, 1.0, (dims,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), dtype=np.float32)
        self.outcome = Outcome()
        self.steps = 0

    def _observe(self) -> np.ndarray:
        s = add_noise(self.sensors(self.robot.pose), self.task.sensor_noise, self.np_random)
        return np.asarray(s, dtype=np.float32)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        start = np.array((options or {}).get("start", self.task.start), dtype=float)
        if self.task.start_spread:
            start += self.np_random.uniform(-self.task.start_spread, self.task.start_spread, 3)
        self.robot.teleport(start)
        self.steps = 0
        self.outcome = Outcome(self.robot.pose.copy())
        return self._observe(), {}

    def inputs(self, action: np.ndarray) -> tuple[float, float]:
        """(u1, u2) of an action in [-1, 1]: what the policy controller commands, too."""
        a = np.clip(np.asarray(action, dtype=float).reshape(-1), -1.0, 1.0)
        u1 = self.task.speed * float(a[0]) if self.task.both_inputs else self.task.speed
        return u1, self.task.turn_limit * float(a[-1])

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        t = self.task
        pose = self.robot.pose.copy()
        before = float(np.hypot(*pose[:2]))
        u1, u2 = self.inputs(action)
        self.robot.step(u1, u2, t.dt)
        self.steps += 1
        x, y, _ = self.robot.pose
        distance = float(np.hypot(x, y))
        reason, final = "", self.robot.pose.copy()
        if t.both_inputs and distance < t.goal_radius:
            reason = "goal"
        elif not t.both_inputs and x >= 0.0:
            reason = "goal line"
            if pose[0] < 0.0:
                final = self._crossing(pose, *self.robot.model.body_velocity(u1, u2))
        elif max(abs(x), abs(y)) > t.bounds:
            reason = "out of bounds"
        truncated = not reason and self.steps >= t.max_steps
        if t.reward == "thesis":
            reward = 100.0 / max(float(np.linalg.norm(self.robot.pose)), 0.01)
        else:
            reward = before - distance
        if reason == "out of bounds":
            reward -= OUT_OF_BOUNDS_PENALTY
        if reason or truncated:
            self.outcome = Outcome(final, self.steps, reason or "step limit")
        info = {"final_distance": self.outcome.final_distance} if reason or truncated else {}
        return self._observe(), float(reward), bool(reason), truncated, info

    def _crossing(self, pose: np.ndarray, v: float, omega: float) -> np.ndarray:
        """Where the step's arc crossed x = 0: the episode's end, not the step's end up to
        dt x speed beyond it."""
        low, high = 0.0, self.task.dt
        for _ in range(40):
            middle = (low + high) / 2
            low, high = (middle, high) if arc(pose, v, omega, middle)[0] < 0 else (low, middle)
        return arc(pose, v, omega, high)
