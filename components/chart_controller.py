"""ChartController: the method's time-axis control on a chart that is not learned.

The base of the reference controllers: a subclass turns what it senses into the robot's
pose estimate and its chained coordinates (``KnownChart``: exact for the unicycle), and this
drives them as the Controller drives phi's: the phases of ``Approach``, and over the last
FINAL_LEAD of sim time moves that end at the instant tau reaches 0 (counted from the stamp of
what was sensed), each replacing the one before, so a command held up in transit does not
overshoot. The body velocity the law asks for becomes the robot's nominal inputs by
the drive model the subclass knows.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from zccm import EventSink
from zccm.algorithms.known_model import KnownChart, nominal_inputs
from zccm.algorithms.time_axis import Approach, TimeAxisLaw
from zccm.components.answers import answers_own_move
from zccm.interfaces.thesis import MotionDone, VelocityCommand
from zccm.sim.kinematics import PIONEER_AXLE, DriveModel

from .controller import FINAL_LEAD
from .run_control import RunControl

FINAL_SEQ_BASE = 3_000_000
RACING = 0.02  # s: a stop this close is left in force rather than raced by the next one


class ChartController(RunControl):
    attributes: Attributes
    class Attributes(RunControl.Attributes):
        poles: tuple[float, float] = (-5.0, -5.0)  # seed 004 places them at (-3, -3)
        speed: float = Field(1.0, gt=0)
        heading_limit: float = 3.0  # |tan theta| the law may ask for (72 degrees)
        axle: float = Field(PIONEER_AXLE, gt=0)  # the drive as the controller knows it
        wheel_radius_ratio: float = Field(1.0, gt=0)

    motion_done = EventSink(MotionDone)

    def configure(self) -> None:
        super().configure()
        a = self.attributes
        self.chart = KnownChart()
        self.drive = DriveModel(axle=a.axle, wheel_radius_ratio=a.wheel_radius_ratio)
        self.finishing: int | None = None
        self.approach = Approach()
        self.last_z: list[float] = [0.0, 0.0, 0.0]

    def begin(self) -> None:
        a = self.attributes
        self.approach = Approach(TimeAxisLaw(a.poles, a.speed, a.heading_limit),
                                 align_above=a.heading_limit, tau_limit=float("inf"))
        self.finishing = None

    def drive_from(self, pose: np.ndarray, stamp: float) -> tuple[float, float]:
        """Command the law's inputs for the robot at ``pose``, sensed at ``stamp``; (u1, u2)."""
        assert self.run_id is not None
        if self.now() > self.deadline:
            self.finish_run(False, "timeout")
            return 0.0, 0.0
        z = self.chart(pose)
        self.last_z = z.tolist()
        drive, turn = self.approach(z)
        u1, u2 = nominal_inputs(self.drive, *self.chart.body_velocity(pose, drive, turn))
        remaining = abs(z[0]) / self.attributes.speed
        if self.approach.phase == "converge" and remaining <= FINAL_LEAD:
            if self.finishing is not None and remaining <= RACING:
                return u1, u2
            self.finishing = FINAL_SEQ_BASE + self.run_id
            self.approach.retries = 0
            self.command.push(VelocityCommand(stamp=self.now(), u1=u1, u2=u2,
                                              until=stamp + remaining, seq=self.finishing,
                                              sender=self.name))
        else:
            self.command.push(VelocityCommand(stamp=self.now(), u1=u1, u2=u2))
        return u1, u2

    def on_motion_done(self, done: MotionDone) -> None:
        awaited = (self.finishing,) if self.run_id is not None and self.finishing else ()
        if answers_own_move(self, self.motion_done, done, awaited):
            self.finish_run(True, "tau reached 0")

    def final_state(self) -> tuple[list[float], float]:
        return self.last_z, 0.0
