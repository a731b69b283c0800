"""Controller: time-axis control through the mapper's facet, until tau = 0 or a timeout.

Each run goes through the phases of ``Approach`` (turn in place, settle the state part, steer
for tau = 0). Over its last FINAL_LEAD of sim time every command is a move that ends at the
instant tau reaches 0, each one replacing the one before: the loop stays closed, and a
command held up on a loaded machine leaves the previous stop in force instead of overshooting.

An observation is phi evaluated at the instant it was sensed (its stamp). With odometry
connected, the controller carries it to the newest odometry instant along the robot's own
motion since then (``advance_along``), so a camera's latency does not become the loop's
(`use_capture_stamp: false` ignores the stamp: the observation counts as current).

With ``step`` set the controller steps instead: each command a timed move of ``step`` s, the
next computed from an observation sensed after the robot reported it done (at rest, for the
Pioneer driver). That is the law in discrete time, as the exploration probes the robot: what
a robot with acceleration ramps, or a sensor much slower than the law, can follow.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource, Facet, Receptacle
from zccm.algorithms.time_axis import Approach, TimeAxisLaw, advance_along
from zccm.components.answers import answers_own_move
from zccm.interfaces.thesis import (
    ChainedState,
    Control,
    Mapping,
    MotionDone,
    OdometryEstimate,
    RunResult,
    SensorObservation,
    VelocityCommand,
)
from zccm.sim.kinematics import wrap_angle

FINAL_SEQ_BASE = 1_000_000  # timed moves of the controller, apart from the explorer's
STEP_SEQ_BASE = 2_000_000  # and its steps, stepping
FINAL_LEAD = 0.3  # s of sim time before tau = 0 from which commands schedule the stop
FINAL_INTERVALS = 2.5  # or this many observation intervals, for a slow sensor


class Controller(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        poles: tuple[float, float] = (-5.0, -5.0)
        speed: float = Field(1.0, gt=0)
        heading_limit: float = 1.2  # |zeta2| the law may ask for: the explored headings
        align_above: float = 1.2  # |zeta2| beyond which a run first turns in place
        tau_limit: float = Field(2.0, gt=0)  # |tau| where settling turns back: explored drive
        use_capture_stamp: bool = True  # bring observations to now with odometry
        # s: each command a timed move this long, sent once the one before is done and the
        # robot sensed at rest (stop-and-go: robots with acceleration ramps, slow sensors);
        # None: a command held and replaced at every observation
        step: float | None = Field(None, gt=0, le=2.0)
        timeout: float = Field(30.0, gt=0)  # s of sim time, when start() gives none

    observation = EventSink(SensorObservation, latest_only=True)  # act on the newest
    motion_done = EventSink(MotionDone)
    odometry = EventSink(OdometryEstimate)
    command = EventSource(VelocityCommand)
    result = EventSource(RunResult)
    chained = EventSource(ChainedState)  # what each command was computed from, for plots
    mapping = Receptacle(Mapping, timeout=2.0)
    control = Facet(Control)

    def configure(self) -> None:
        self.run_id: int | None = None
        self.finishing: int | None = None
        self.mixing = np.eye(2)
        self.deadline = self.started = self.previous_stamp = 0.0
        self.interval = 0.01
        self.last_z: list[float] = [0.0, 0.0, 0.0]
        self.ages: list[float] = []
        self.approach = Approach()
        self.path: deque[tuple[float, float, float, float]] = deque(maxlen=400)
        self.moving: int | None = None  # stepping: the seq of the step under way
        self.rested = 0.0  # stepping: when the last step was seen done
        self.steps = 0

    def start(self, run: int, timeout: float) -> bool:
        a = self.attributes
        self.approach = Approach(TimeAxisLaw(a.poles, a.speed, a.heading_limit), a.align_above,
                                 tau_limit=a.tau_limit)
        self.run_id, self.finishing, self.moving = run, None, None
        self.ages = []
        self.mixing = np.array(self.mapping.inputs())
        self.started = self.now()
        self.deadline = self.started + (timeout or self.attributes.timeout)
        return True

    def end(self, run: int) -> bool:
        if run != self.run_id:
            return False
        self.command.push(VelocityCommand(stamp=self.now(), u1=0.0, u2=0.0))
        self._report(False, "ended by the caller")
        return True

    def on_odometry(self, estimate: OdometryEstimate) -> None:
        self.path.append((estimate.stamp, estimate.x, estimate.y, estimate.theta))

    def _present(self, z: np.ndarray, stamp: float) -> tuple[np.ndarray, float]:
        """(z, instant): the observation's z brought to the newest odometry, if it can be."""
        if not self.attributes.use_capture_stamp:
            return z, self.now()
        path = np.array(self.path) if self.path else np.zeros((0, 4))
        if len(path) < 2 or path[0, 0] > stamp or path[-1, 0] <= stamp:
            return z, stamp
        later = path[path[:, 0] > stamp]
        before = path[path[:, 0] <= stamp][-1]
        weight = (stamp - before[0]) / (later[0, 0] - before[0])
        start = before[1:] + weight * (later[0, 1:] - before[1:])
        start[2] = before[3] + weight * wrap_angle(later[0, 3] - before[3])
        poses = np.vstack([start, later[:, 1:]])
        return advance_along(z, poses, self.mixing), float(later[-1, 0])

    def on_observation(self, observation: SensorObservation) -> None:
        if observation.stamp > self.previous_stamp:
            self.interval = 0.8 * self.interval + 0.2 * (observation.stamp - self.previous_stamp)
            self.previous_stamp = observation.stamp
        if self.run_id is None:
            return
        if observation.stamp < self.started:  # sensed before this run began (a late frame)
            return
        if self.now() > self.deadline:
            self.command.push(VelocityCommand(stamp=self.now(), u1=0.0, u2=0.0))
            self._report(False, "timeout")
            return
        step = self.attributes.step
        if step is not None and (self.moving is not None or observation.stamp < self.rested):
            return  # a step is under way, or this was sensed before it ended
        sensed = np.array(self.mapping.to_chained(observation.s))
        self.last_z = sensed.tolist()
        self.ages.append(self.now() - observation.stamp)
        z, instant = self._present(sensed, observation.stamp)
        drive, turn = self.approach(z)
        self.chained.push(ChainedState(stamp=instant, run=self.run_id, z=z.tolist(),
                                       phase=self.approach.phase))
        remaining = abs(z[0]) / self.attributes.speed
        u1, u2 = (float(u) for u in self.mixing @ np.array([drive, turn]))
        if step is not None:
            self._step(u1, u2, remaining if self.approach.phase == "converge"
                       and remaining <= step else None)
            return
        if self.finishing is not None and remaining <= self.interval:
            return  # the stop in force is as good as the next one would be, and not racing it
        lead = max(FINAL_LEAD, FINAL_INTERVALS * self.interval)
        if self.approach.phase == "converge" and remaining <= lead:
            self.finishing = FINAL_SEQ_BASE + self.run_id
            self.approach.retries = 0
            self.command.push(VelocityCommand(stamp=self.now(), u1=u1, u2=u2,
                                              until=instant + remaining,
                                              seq=self.finishing, sender=self.name))
            return
        self.command.push(VelocityCommand(stamp=self.now(), u1=u1, u2=u2))

    def _step(self, u1: float, u2: float, last: float | None) -> None:
        """One timed move of ``step`` s; ``last``: the final one, that long, ending at tau = 0."""
        assert self.run_id is not None and self.attributes.step is not None
        if last is not None and last < 1e-3:  # already there
            self.command.push(VelocityCommand(stamp=self.now(), u1=0.0, u2=0.0))
            self._report(True, "tau reached 0")
            return
        self.steps += 1
        if last is not None:
            self.finishing = FINAL_SEQ_BASE + self.run_id
            self.approach.retries = 0
        self.moving = self.finishing if last is not None else STEP_SEQ_BASE + self.steps
        self.command.push(VelocityCommand(stamp=self.now(), u1=u1, u2=u2, seq=self.moving,
                                          duration=last if last is not None
                                          else self.attributes.step, sender=self.name))

    def on_motion_done(self, done: MotionDone) -> None:
        awaited = {seq for seq in (self.moving, self.finishing) if seq is not None}
        if not answers_own_move(self, self.motion_done, done, awaited):
            return
        if done.seq == self.moving:
            self.moving, self.rested = None, done.stamp
        if done.seq == self.finishing:
            self._report(True, "tau reached 0")

    def _report(self, converged: bool, reason: str) -> None:
        assert self.run_id is not None
        self.result.push(RunResult(run=self.run_id, converged=converged, reason=reason,
                                   sim_time_s=self.now() - self.started,
                                   final_chained=self.last_z,
                                   observation_age_s=float(np.mean(self.ages or [0.0]))))
        self.run_id = self.finishing = None
