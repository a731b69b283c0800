"""Explorer: runs Stage 1 and Stage 2 on the robot through commands and observations."""

from __future__ import annotations

import threading
from collections import deque

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource, Facet, NotConnected, Receptacle
from zccm.algorithms.exploration import ExplorationConfig, ExplorationMethod
from zccm.components.answers import answers_own_move
from zccm.errors import DeviceError
from zccm.interfaces.thesis import (
    Exploration,
    ExplorationDataset,
    Motion,
    MotionDone,
    SensorObservation,
    VelocityCommand,
)


class Explorer(Component):
    attributes: Attributes
    class Attributes(Component.Attributes, ExplorationConfig):
        """Every setting of the exploration (ExplorationConfig), and the probe's own."""

        move_timeout: float = Field(5.0, gt=0)  # s of sim time beyond a move's own duration
        average: int = Field(1, ge=1)  # observations averaged at each stop: noisy sensors

    observation = EventSink(SensorObservation)
    motion_done = EventSink(MotionDone)
    command = EventSource(VelocityCommand)
    dataset = EventSource(ExplorationDataset)
    exploration = Facet(Exploration)
    # the robot's driver, where it makes moves in steps: the probes are scaled to them
    moves = Receptacle(Motion, optional=True)

    def configure(self) -> None:
        self.requested = threading.Event()
        self.recent: deque[SensorObservation] = deque(maxlen=self.attributes.average)
        self.done_seq = 0
        self.done_stamp = 0.0
        self.seq = 0

    def on_observation(self, observation: SensorObservation) -> None:
        self.recent.append(observation)

    def on_motion_done(self, done: MotionDone) -> None:
        awaited = (self.seq,) if self.done_seq < self.seq else ()
        if answers_own_move(self, self.motion_done, done, awaited):
            self.done_seq, self.done_stamp = done.seq, done.stamp

    def start(self) -> bool:
        self.requested.set()
        return True

    # -- the probe the method drives -------------------------------------------------------
    def move(self, u1: float, u2: float, duration: float) -> None:
        self.seq += 1
        seq = self.seq
        self.command.push(VelocityCommand(stamp=self.now(), u1=u1, u2=u2, duration=duration,
                                          seq=seq, sender=self.name))
        limit = duration + self.attributes.move_timeout
        if not self.wait_for(lambda: self.done_seq >= seq, timeout=limit):
            raise DeviceError(
                f"move {seq} ({duration:.3f} s) was never reported done: no MotionDone from "
                f"the robot within {limit:.3f} s of simulated time (its duration and "
                "move_timeout). A robot that makes a move again takes longer (raise "
                "explorer.move_timeout); over a slow link a free-running clock runs past it "
                "while the answer travels (the lockstep clock, clock.lead, waits for it)")

    def observe(self) -> np.ndarray:
        """The mean of the first ``average`` observations sensed after the robot stopped."""
        settled, wanted = self.done_stamp, self.attributes.average
        if not self.wait_for(lambda: len(self.recent) == wanted
                             and self.recent[0].stamp >= settled,
                             timeout=self.attributes.move_timeout):
            raise DeviceError(f"no {wanted} observation(s) arrived within "
                              f"{self.attributes.move_timeout:g} s of simulated time after the "
                              f"robot stopped (at {settled:.3f} s)")
        return np.mean([o.s for o in list(self.recent)], axis=0)

    def run(self) -> None:
        self.wait_for(self.requested.is_set, poll=0.1)  # on the deployment clock: in step
        config: ExplorationConfig = self.attributes
        try:
            step = self.moves.resolution()
        except NotConnected:  # a robot that makes any move: the probes as the method says
            pass
        else:
            config = self.attributes.model_copy(update={"resolution": (step.drive, step.turn)})
            self.log.info("the robot moves in steps of %.3g mm and %.3g deg (a unit for a %g s"
                          " cycle): every move is a whole number of them", step.drive * 1000,
                          np.degrees(step.turn), step.cycle)
        method = ExplorationMethod(self, config, report=lambda text, done, total:
                                   self.progress(done, total, text=text))
        virtual, data = method.run()
        s, z = data.arrays()
        self.dataset.push(ExplorationDataset(
            observations=s.tolist(), chained=z.tolist(), stages=data.stage,
            for_fit=data.for_fit,
            virtual_rotation=virtual.rotation, drive_per_unit=virtual.drive_per_unit,
            jacobians=virtual.jacobians.tolist(), mixing=virtual.mixing.tolist()))
        self.log.info("explored: %d observations (stage 1: %d, stage 2: %d)", len(data.stage),
                      data.count(1), data.count(2))
