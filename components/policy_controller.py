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
from pydantic import Field, field_validator

from zccm import Component, EventSink, EventSource, Facet
from zccm.interfaces.thesis import Control, RunResult, SensorObservation, VelocityCommand


class PolicyController(Component):
    class Attributes(Component.Attributes):
        policy: Path  # a zip written by tools/compare_baselines.py (algorithms/ppo.py)
        timeout: float = Field(30.0, gt=0)  # s of sim time, when start() gives none

        @field_validator("policy")
        @classmethod
        def present(cls, value: Path) -> Path:
            if not value.is_file():  # before anything starts; its content is read in configure
                raise ValueError(f"{value}: no such policy file (python "
                                 "tools/compare_baselines.py writes them)")
            return value

    observation = EventSink(SensorObservation, latest_only=True)
    command = EventSource(VelocityCommand)
    result = EventSource(RunResult)
    control = Facet(Control)

    def configure(self) -> None:
        from zccm.algorithms import ppo  # the baselines extra: a SetupError says if it is absent
        from zccm.sim.steering_env import SteeringEnv

        self.model, self.task = ppo.load(self.attributes.policy)
        self.env = SteeringEnv(self.task)  # for its action-to-input rule only
        self.act = ppo.act
        self.run_id: int | None = None
        self.next_action = self.deadline = self.started = 0.0
        self.steps = 0
        self.last_s: list[float] = []
        self.ages: list[float] = []

    def start(self, run: int, timeout: float) -> bool:
        self.run_id, self.steps, self.ages = run, 0, []
        self.started = self.next_action = self.now()
        self.deadline = self.started + (timeout or self.attributes.timeout)
        return True

    def end(self, run: int) -> bool:
        if run != self.run_id:
            return False
        self._stop(True, "goal line reached")
        return True

    def on_observation(self, observation: SensorObservation) -> None:
        if self.run_id is None or observation.stamp < self.started:
            return
        now = self.now()
        if now > self.deadline:
            self._stop(False, "timeout")
            return
        if now < self.next_action:
            return
        if self.steps >= self.task.max_steps:
            self._stop(False, "step limit")
            return
        u1, u2 = self.env.inputs(self.act(self.model, np.array(observation.s)))
        self.command.push(VelocityCommand(stamp=now, u1=u1, u2=u2))
        self.steps += 1
        self.last_s = list(observation.s)
        self.ages.append(now - observation.stamp)
        self.next_action += self.task.dt

    def _stop(self, converged: bool, reason: str) -> None:
        assert self.run_id is not None
        self.command.push(VelocityCommand(stamp=self.now(), u1=0.0, u2=0.0))
        self.result.push(RunResult(run=self.run_id, converged=converged, reason=reason,
                                   sim_time_s=self.now() - self.started,
                                   final_chained=self.last_s,
                                   observation_age_s=float(np.mean(self.ages or [0.0]))))
        self.run_id = None
