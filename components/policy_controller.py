"""PolicyController: drives the robot with a trained PPO policy, in the method's plans.

The policy sees what it saw in training (sim/steering_env.py): the sensor vector s only. Every
``dt`` of its task, in sim time, it acts on the newest observation and holds (u1, u2) until
the next; the run ends when the experiment says the goal line is reached (``end``), at the
task's step limit, or on the timeout. The policy file carries its task, so the step, speed
and turn limit are the ones it was trained with.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import field_validator

from zccm import EventSink
from zccm.interfaces.thesis import SensorObservation, VelocityCommand

from .run_control import RunControl


class PolicyController(RunControl):
    attributes: Attributes
    class Attributes(RunControl.Attributes):
        policy: Path  # a zip written by tools/compare_baselines.py (algorithms/ppo.py)

        @field_validator("policy")
        @classmethod
        def present(cls, value: Path) -> Path:
            if not value.is_file():  # before anything starts; its content is read in configure
                raise ValueError(f"{value}: no such policy file (python "
                                 "tools/compare_baselines.py writes them)")
            return value

    observation = EventSink(SensorObservation, latest_only=True)
    ENDED = (True, "goal line reached")  # the experiment ends a run where the task does

    def configure(self) -> None:
        super().configure()
        from zccm.algorithms import ppo  # the baselines extra: a SetupError says if it is absent
        from zccm.sim.steering_env import SteeringEnv

        self.model, self.task = ppo.load(self.attributes.policy)
        self.env = SteeringEnv(self.task)  # for its action-to-input rule only
        self.act = ppo.act
        self.next_action = 0.0
        self.steps = 0
        self.last_s: list[float] = []
        self.ages: list[float] = []

    def begin(self) -> None:
        self.steps, self.ages, self.next_action = 0, [], self.started

    def on_observation(self, observation: SensorObservation) -> None:
        if self.run_id is None or observation.stamp < self.started:
            return
        now = self.now()
        if now > self.deadline:
            self.finish_run(False, "timeout")
            return
        if now < self.next_action:
            return
        if self.steps >= self.task.max_steps:
            self.finish_run(False, "step limit")
            return
        u1, u2 = self.env.inputs(self.act(self.model, np.array(observation.s)))
        self.command.push(VelocityCommand(stamp=now, u1=u1, u2=u2))
        self.steps += 1
        self.last_s = list(observation.s)
        self.ages.append(now - observation.stamp)
        self.next_action += self.task.dt

    def final_state(self) -> tuple[list[float], float]:
        return self.last_s, float(np.mean(self.ages or [0.0]))
