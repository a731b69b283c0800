"""How the Pioneer driver turns timed moves into the speeds a robot with acceleration ramps
takes, instant by instant (plain code: no Zenoh, no link).

A timed move (u1, u2) for T s means the unicycle's travel (u1 T, u2 T). A robot ramps its
speeds at its accelerations, so sending (u1, u2) for T s travels less than that whenever T is
short against the ramps (20 ms at 1 m/s against 0.3 m/s^2: 1.2 mm of 20), and the two axes
ramp at different rates, so the path is not the arc asked for. A *shaped* move keeps both:
both speeds follow one time profile f(t) (so the path is the same arc, travelled at another
pace), ramped at accelerations in the ratio of the speeds, and f is held for as long as makes
its integral T. The robot is at rest at the end, which is when the move is reported done.

For accelerations a (fraction of the speeds per s^2, the most both axes allow), a move of T
s with T a >= 1 is held at full speed for T s and coasts 1 / a to rest; a shorter one is a
triangle that peaks at sqrt(a T) of the speeds, held sqrt(T / a) s and coasting as long.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from zccm.interfaces.thesis import MotionDone, VelocityCommand

EPSILON = 1e-9  # s: instants closer than this are the same tick


@dataclass(frozen=True)
class Ramps:
    """How fast the robot may change its speeds: per axis the smaller of its acceleration
    and deceleration, as its CONFIG packet reports them (mm/s^2, deg/s^2)."""

    linear: float
    angular: float

    def rate(self, speeds: tuple[float, float]) -> float:
        """The fastest common profile (1/s^2) for ``speeds`` (mm/s, deg/s)."""
        bounds = [limit / abs(speed) for speed, limit in zip(speeds, (self.linear, self.angular),
                                                             strict=True) if abs(speed) > 1e-9]
        return min(bounds) if bounds else math.inf

    def accelerations(self, speeds: tuple[float, float], rate: float) -> tuple[int, int]:
        """SETA and SETRA for the profile, in whole units rounded up (each axis then reaches
        its peak in time, so its travel is the peak times the time held), at most the ramps;
        an axis that does not move keeps the robot's full ramp."""
        def axis(speed: float, limit: float) -> int:
            if abs(speed) <= 1e-9 or not math.isfinite(rate):
                return round(limit)
            return max(1, min(round(limit), math.ceil(rate * abs(speed) - 1e-9)))

        return axis(speeds[0], self.linear), axis(speeds[1], self.angular)


@dataclass(frozen=True)
class Shape:
    scale: float  # the fraction of the move's speeds the profile peaks at
    drive: float  # s the scaled speeds are commanded
    coast: float  # s from the stop to rest
    accelerations: tuple[int, int]  # SETA and SETRA while the move runs


def shape(speeds: tuple[float, float], duration: float, ramps: Ramps) -> Shape:
    """The shaped form of a move of ``duration`` s at ``speeds`` (mm/s, deg/s)."""
    rate = ramps.rate(speeds)
    accelerations = ramps.accelerations(speeds, rate)
    if not math.isfinite(rate):
        return Shape(1.0, duration, 0.0, accelerations)
    if duration * rate >= 1.0:
        return Shape(1.0, duration, 1.0 / rate, accelerations)
    peak = math.sqrt(rate * duration)
    return Shape(peak, peak / rate, peak / rate, accelerations)


def in_whole_units(form: Shape, speeds: tuple[float, float], duration: float,
                   ramps: Ramps) -> Shape:
    """``form`` with both peaks in whole units (a wall clock: the robot gets the same whole
    mm/s and deg/s for the whole hold), held as long as makes the leading axis's travel (the
    one nearest its ramp) exact. The lead's peak is rounded down, then lowered further (the
    move held up to twice as long) to the whole number whose ratio to the other axis's
    whole number is nearest the move's: that keeps the arc. A lower peak held longer still
    reaches its peak in time at the same accelerations."""
    moving = [(abs(speed) / limit, axis) for axis, (speed, limit) in
              enumerate(zip(speeds, (ramps.linear, ramps.angular), strict=True))
              if abs(speed) > 1e-9]
    if not moving:
        return form
    lead_axis = max(moving)[1]
    lead, other = abs(speeds[lead_axis]), abs(speeds[1 - lead_axis])
    ratio = other / lead
    top = max(1, math.floor(lead * form.scale + 1e-9))

    def mismatch(whole: int) -> float:  # of the other axis, relative to its speed
        return abs(round(whole * ratio) - whole * ratio) / (whole * ratio)

    whole = top
    if ratio > 0:
        candidates = range(top, max(0, top // 2), -1)
        close = [w for w in candidates if mismatch(w) <= 1e-3]
        whole = close[0] if close else min(candidates, key=mismatch)
    acceleration = form.accelerations[lead_axis]
    return Shape(whole / lead, lead * duration / whole, whole / acceleration,
                 form.accelerations)


def stop_lead(speeds: tuple[float, float], ramps: Ramps) -> tuple[float, tuple[int, int]]:
    """For a move that ends at a given instant: how long before it to stop, so that the
    travel while slowing down ends there too (half the time to rest), and the
    decelerations that keep the arc."""
    rate = ramps.rate(speeds)
    return (0.0 if not math.isfinite(rate) else 0.5 / rate), ramps.accelerations(speeds, rate)


@dataclass(eq=False)  # a move is itself, whatever its fields: the dither follows it
class Move:
    u1: float
    u2: float
    seq: int
    duration: float = 0.0
    until: float | None = None  # the instant it is at rest, once known
    stop_at: float | None = None  # shaped: the instant its speeds go to zero
    scale: float = 1.0
    accelerations: tuple[int, int] | None = None  # shaped: SETA and SETRA while it runs


@dataclass
class MoveSchedule:
    """Which speeds the robot should have at each instant, from the commands so far.

    A timed move starts when the one before it ends and is reported done at its end; one
    given with ``until`` replaces what is pending and ends at that instant; a command without
    a duration is held until the next one, for at most ``watchdog`` s. With ``ramps`` the
    timed moves are shaped (see the module's docstring) and a move with ``until`` stops early
    by what slowing down travels.
    """

    watchdog: float = 1.0
    ramps: Ramps | None = None
    whole_units: bool = False  # shaped moves held at whole mm/s or deg/s (a wall clock)
    to_units: tuple[float, float] = (1000.0, math.degrees(1.0))  # (u1, u2) -> mm/s, deg/s
    moves: deque[Move] = field(default_factory=deque)
    hold: tuple[float, float] = (0.0, 0.0)
    last_command: float = 0.0
    ended: set[int] = field(default_factory=set)
    watchdog_stops: int = 0
    at: float = 0.0  # the instant of the last look

    def command(self, message: VelocityCommand, now: float) -> None:
        self.last_command = now
        if message.until is not None:
            if message.seq in self.ended:
                return
            self.moves.clear()
            move = Move(message.u1, message.u2, message.seq, until=message.until)
            if self.ramps is not None:
                lead, move.accelerations = stop_lead(self._units(move), self.ramps)
                move.stop_at, move.until = message.until - lead, message.until + lead
            self.moves.append(move)
        elif message.duration > 0:
            self.moves.append(Move(message.u1, message.u2, message.seq, message.duration))
        else:
            self.moves.clear()
            self.hold = (message.u1, message.u2)

    def _units(self, move: Move) -> tuple[float, float]:
        return move.u1 * self.to_units[0], move.u2 * self.to_units[1]

    def _begin(self, move: Move, start: float) -> None:
        if self.ramps is None:
            move.until = start + move.duration
            return
        form = shape(self._units(move), move.duration, self.ramps)
        if self.whole_units:
            form = in_whole_units(form, self._units(move), move.duration, self.ramps)
        move.scale, move.accelerations = form.scale, form.accelerations
        move.stop_at = start + form.drive
        move.until = move.stop_at + form.coast

    def due(self, now: float) -> tuple[tuple[float, float], list[MotionDone]]:
        """The speeds for ``now`` and the moves that ended by then (stamped with their end)."""
        done: list[MotionDone] = []
        start = self.at = now
        while self.moves:
            move = self.moves[0]
            if move.until is None:
                self._begin(move, start)
            assert move.until is not None
            if move.until > now + EPSILON:  # ticks are sums of steps: 0.1 may be 0.0999...
                if move.stop_at is not None and move.stop_at <= now + EPSILON:
                    return (0.0, 0.0), done
                return (move.u1 * move.scale, move.u2 * move.scale), done
            self.moves.popleft()
            self.ended.add(move.seq)
            done.append(MotionDone(seq=move.seq, stamp=move.until))
            start = move.until
            self.hold = (0.0, 0.0)
        if self.hold != (0.0, 0.0) and now - self.last_command > self.watchdog:
            self.hold = (0.0, 0.0)
            self.watchdog_stops += 1
        return self.hold, done

    def stop(self) -> list[int]:
        """Drop every pending move and the held command; the seqs of the moves dropped."""
        cut = [move.seq for move in self.moves]
        self.moves.clear()
        self.hold = (0.0, 0.0)
        return cut

    def at_rest_next(self) -> bool:
        """Nothing is to move the robot now: a move that just ended leaves it at rest."""
        return not self.moves and self.hold == (0.0, 0.0)

    def next_change(self) -> float | None:
        """When the speeds change next by themselves: a shaped move's stop, or a move's
        end."""
        if not self.moves:
            return None
        move = self.moves[0]
        return move.stop_at if self._driving(move) and move.stop_at is not None else move.until

    def current(self) -> tuple[object, ...]:
        """What the present speeds belong to: a phase of a move, or the held command."""
        if not self.moves:
            return ("hold", *self.hold)
        move = self.moves[0]
        return (move, self._driving(move))

    def accelerations(self) -> tuple[int, int] | None:
        """SETA and SETRA the present move runs with; None: the robot's full ramps."""
        return self.moves[0].accelerations if self.moves else None

    def _driving(self, move: Move) -> bool:
        return move.stop_at is None or self.at + EPSILON < move.stop_at


@dataclass
class Dither:
    """Whole-unit speeds (mm/s, deg/s, or VEL2's 20 mm/s) whose travel follows the wanted
    one tick by tick: each tick sends the speed that brings the travel since the present
    move began to what the move wants by the next tick, or by its end within that tick.
    On a simulated clock the robot's time is the same ticks, so a move's travel is what its
    duration and speeds say, not rounded to whole units and whole ticks."""

    owner: object = None
    began: float = 0.0
    travel: tuple[float, float] = (0.0, 0.0)  # units * s since the move began
    sent: tuple[int, int] = (0, 0)
    at: float = 0.0

    def speeds(self, owner: object, wanted: tuple[float, float], now: float,
               ends: float | None, step: float) -> tuple[int, int]:
        elapsed = now - self.at
        self.travel = (self.travel[0] + self.sent[0] * elapsed,
                       self.travel[1] + self.sent[1] * elapsed)
        self.at = now
        if owner != self.owner:
            self.owner, self.began, self.travel = owner, now, (0.0, 0.0)
        until = now + step if ends is None else min(now + step, ends)
        owed = [w * (until - self.began) - t for w, t in zip(wanted, self.travel, strict=True)]
        self.sent = (round(owed[0] / step), round(owed[1] / step))
        return self.sent
