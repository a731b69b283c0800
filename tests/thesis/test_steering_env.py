"""The PPO task's environment: gymnasium's API, and the dynamics of sim/."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the baselines extra is not installed: "
                          "pip install torch==2.13.0 && pip install -e '.[baselines]'")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from zccm.sim.kinematics import DriveModel, Robot  # noqa: E402
from zccm.sim.sensors import SensorModel  # noqa: E402
from zccm.sim.steering_env import OUT_OF_BOUNDS_PENALTY, SteeringEnv, SteeringTask  # noqa: E402


@pytest.mark.filterwarnings("ignore:.*Box observation space:UserWarning")  # s is unbounded
@pytest.mark.parametrize("task", [SteeringTask(), SteeringTask(sensor_map="H3", both_inputs=True,
                                                               reward="progress",
                                                               sensor_noise=0.01)])
def test_the_env_passes_gymnasiums_checker(task: SteeringTask) -> None:
    check_env(SteeringEnv(task), skip_render_check=True)


@pytest.mark.parametrize("ratio", [1.0, 1.5])
def test_steps_are_the_robot_of_sim_seen_through_the_map(ratio: float) -> None:
    task = SteeringTask(sensor_map="H2", wheel_radius_ratio=ratio)
    env = SteeringEnv(task)
    observation, _ = env.reset(seed=3)
    robot = Robot(DriveModel(wheel_radius_ratio=ratio), np.array(task.start))
    sensors = SensorModel("H2")
    assert observation == pytest.approx(sensors(robot.pose), rel=1e-6)
    for action in (0.3, -0.2, 0.1):
        observation, *_ = env.step(np.array([action], dtype=np.float32))
        robot.step(task.speed, task.turn_limit * float(np.float32(action)), task.dt)
        assert observation == pytest.approx(sensors(robot.pose), rel=1e-6)
        assert env.robot.pose == pytest.approx(robot.pose)


def test_an_episode_ends_at_the_goal_line_with_the_crossing_as_its_outcome() -> None:
    env = SteeringEnv(SteeringTask(start=(-0.25, 0.1, 0.0)))
    env.reset(seed=0)
    ends = []
    for _ in range(5):
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        ends.append((terminated, truncated))
        if terminated:
            break
    assert ends[-1] == (True, False) and len(ends) == 3  # x = -0.25 + 0.1 k reaches 0 at k = 3
    assert env.outcome.reason == "goal line"
    assert env.outcome.final_pose[0] == pytest.approx(0.0, abs=1e-9)  # the crossing itself
    assert info["final_distance"] == pytest.approx(0.1)


def test_bounds_the_step_limit_and_both_inputs() -> None:
    env = SteeringEnv(SteeringTask(start=(-3.95, 0.0, np.pi), reward="progress"))
    env.reset(seed=0)
    _, reward, terminated, _, _ = env.step(np.zeros(1, dtype=np.float32))
    assert terminated and env.outcome.reason == "out of bounds"
    assert reward == pytest.approx(-0.1 - OUT_OF_BOUNDS_PENALTY)
    env = SteeringEnv(SteeringTask(both_inputs=True, max_steps=4))
    env.reset(seed=0)
    for _ in range(4):
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
    assert truncated and not terminated and env.outcome.reason == "step limit"
    assert env.robot.pose == pytest.approx(SteeringTask().start)  # u1 = 0: it stood still
    env = SteeringEnv(SteeringTask(both_inputs=True, start=(-0.08, 0.0, 0.0)))
    env.reset(seed=0)
    _, _, terminated, _, _ = env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert terminated and env.outcome.reason == "goal"


def test_the_thesis_reward_grows_towards_the_origin() -> None:
    env = SteeringEnv(SteeringTask(start=(-1.0, 0.0, 0.0)))
    env.reset(seed=0)
    rewards = [env.step(np.zeros(1, dtype=np.float32))[1] for _ in range(5)]
    assert rewards == pytest.approx([100 / (1.0 - 0.1 * k) for k in range(1, 6)])
    with pytest.raises(ValueError, match="reward 'dense'"):
        SteeringTask(reward="dense")
