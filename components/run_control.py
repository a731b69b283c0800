"""RunControl: what every controller behind the Control facet keeps of its runs.

Which run is under way, since when and until when; each run ends with the robot told to
stop and one RunResult. A subclass sets up its own state for a run in ``begin`` and says
with ``ENDED`` what a run ended by the caller (``Control.end``) counts as.
"""

from __future__ import annotations

from pydantic import Field

from zccm import Component, EventSource, Facet
from zccm.interfaces.thesis import Control, RunResult, VelocityCommand


class RunControl(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        timeout: float = Field(30.0, gt=0)  # s of sim time, when start() gives none

    command = EventSource(VelocityCommand)
    result = EventSource(RunResult)
    control = Facet(Control)
    ENDED: tuple[bool, str] = (False, "ended by the caller")  # (converged, reason)

    def configure(self) -> None:
        self.run_id: int | None = None
        self.started = self.deadline = 0.0

    def begin(self) -> None:
        """A run's own state, when it starts."""

    def start(self, run: int, timeout: float) -> bool:
        self.run_id, self.started = run, self.now()
        self.deadline = self.started + (timeout or self.attributes.timeout)
        self.begin()
        return True

    def end(self, run: int) -> bool:
        if run != self.run_id:
            return False
        self.finish_run(*self.ENDED)
        return True

    def final_state(self) -> tuple[list[float], float]:
        """(what the run's result reports as its final coordinates, mean observation age)."""
        return [], 0.0

    def finish_run(self, converged: bool, reason: str) -> None:
        assert self.run_id is not None
        self.command.push(VelocityCommand(stamp=self.now(), u1=0.0, u2=0.0))
        final, age = self.final_state()
        self.result.push(RunResult(run=self.run_id, converged=converged, reason=reason,
                                   sim_time_s=self.now() - self.started,
                                   final_chained=final, observation_age_s=age))
        self.run_id = None
