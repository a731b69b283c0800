"""PPO on the steering task, with stable-baselines3: train, save with the task, evaluate.

Needs the ``baselines`` extra (``pip install -e '.[baselines]'``); importing this module
without it raises a ``SetupError`` that says so. Two budgets:

- ``matched``: the thesis's 2926 observations. PPO updates once per rollout of ``n_steps``;
  with stable-baselines3's default of 2048 it would update once in the whole budget, so the
  rollout is 154 steps (19 updates, exactly 2926 observations) in minibatches of 77.
- ``converged``: 1e5 observations, rollouts of 1024 in minibatches of 64.

The discount is the thesis's 0.997. A policy file is stable-baselines3's zip with the task it
was trained on added as ``zccm-task.json``, so the policy controller drives with the same
step, speed and turn limit.
"""

from __future__ import annotations

import json
import time
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from zccm.errors import SetupError

try:
    from stable_baselines3 import PPO
except ImportError as exc:  # the extra is absent
    raise SetupError(
        "PPO needs the baselines extra: pip install torch==2.13.0 (a CPU build) and pip "
        f"install -e '.[baselines]' ({exc})") from None

from zccm.sim.steering_env import SteeringEnv, SteeringTask

TASK_ENTRY = "zccm-task.json"


@dataclass(frozen=True)
class Budget:
    name: str
    observations: int
    n_steps: int
    batch_size: int
    n_epochs: int = 10


BUDGETS = {
    "matched": Budget("matched", 2926, 154, 77),
    "converged": Budget("converged", 100_000, 1024, 64),
    "quick": Budget("quick", 10_000, 512, 64),
}
GAMMA = 0.997  # the thesis's discount


@dataclass
class Trained:
    model: PPO
    task: SteeringTask
    budget: Budget
    seed: int
    observations: int
    wall_s: float


def train(task: SteeringTask, budget: Budget, seed: int) -> Trained:
    started = time.perf_counter()
    env = SteeringEnv(task)
    model = PPO("MlpPolicy", env, n_steps=budget.n_steps, batch_size=budget.batch_size,
                n_epochs=budget.n_epochs, gamma=GAMMA, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=budget.observations)
    return Trained(model, task, budget, seed, int(model.num_timesteps),
                   time.perf_counter() - started)


def evaluate(model: PPO, task: SteeringTask, start: tuple[float, float, float] | None = None,
             seed: int = 0) -> tuple[float, str, int]:
    """One deterministic episode: (final distance, how it ended, steps)."""
    env = SteeringEnv(task)
    observation, _ = env.reset(seed=seed, options={"start": start} if start else None)
    done = False
    while not done:
        action, _ = model.predict(observation, deterministic=True)
        observation, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    return env.outcome.final_distance, env.outcome.reason, env.outcome.steps


def save(trained: Trained, path: Path) -> Path:
    path = Path(path).with_suffix(".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    trained.model.save(path)
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr(TASK_ENTRY, json.dumps(asdict(trained.task)))
    return path


def load(path: Path) -> tuple[PPO, SteeringTask]:
    """The policy and its task; a SetupError naming the file if it is not one of ours."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            fields = json.loads(archive.read(TASK_ENTRY))
    except OSError as exc:
        raise SetupError(f"{path}: cannot read the policy: {exc.strerror or exc}") from None
    except (zipfile.BadZipFile, KeyError, ValueError) as exc:
        raise SetupError(f"{path}: not a zccm PPO policy ({exc})") from None
    fields["start"] = tuple(fields["start"])
    return PPO.load(path, device="cpu"), SteeringTask(**fields)


def act(model: PPO, s: np.ndarray) -> np.ndarray:
    action, _ = model.predict(np.asarray(s, dtype=np.float32), deterministic=True)
    return np.asarray(action)
