"""How the Pioneer driver turns timed moves into what a robot's firmware does: whole cycles
(plain code: no Zenoh, no link).

A Pioneer's firmware, and a simulator's loop (Stage, MobileSim and AMRISim step every
100 ms), take their client's speeds once per cycle and hold them for whole cycles: a pulse
shorter than a cycle travels nothing or a whole cycle, by its phase. ARIA's ArRobot sends its
commands once per cycle, in the task cycle that each SIP starts; so does the driver. Each SIP
opens a cycle (``MoveSchedule.cycle``), and what is sent then holds until the next one.

A timed move (u1, u2) for T s is a travel (u1 T, u2 T) along an arc. It runs as n whole
cycles, n the duration in cycles (at least one), raised until the speeds are within the
robot's tops and its ramps reach them within the hold; the speeds per cycle are whole units
whose running sum follows the travel, so the total is the travel to a unit-cycle (0.1 mm and
0.1 degree at 100 ms) and every cycle keeps the arc's ratio. With ramps equal up and down
(SETA and SETRA set so, in the ratio of the speeds), what slowing down adds is what speeding
up lost, and both axes follow one profile: the same arc.

A move ends on odometry, as ARIA's isMoveDone and isHeadingDone: once a SIP shows that the
robot moved and then one shows it still (at rest, its pose as in the SIP before), the travel
since the move's start pose is compared with the move's; a shortfall beyond the odometry's
tolerance (a cycle lost to a late packet) is driven as a correction, at most ``corrections``
times. Only then is the move reported done, stamped with that SIP: what is sensed from then
on is where it stopped. A move that no SIP shows settled within ``settle_timeout`` of when
its ramps bring it to rest is reported done anyway, and counted; one that no SIP showed at
all (its speeds fell within one of the firmware's input slots and never held) is made
again, as a correction.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

from zccm.interfaces.thesis import MotionDone, VelocityCommand

Pair = tuple[float, float]
SLOW_CORRECTION = 1.0  # s a correction may take beyond the move's own speeds


@dataclass(frozen=True)
class Ramps:
    """How fast the robot may change its speeds: per axis the smaller of its acceleration
    and deceleration, as its CONFIG packet reports them (mm/s^2, deg/s^2)."""

    linear: float
    angular: float

    def rate(self, speeds: Pair) -> float:
        """The fastest common profile (1/s^2) for ``speeds`` (mm/s, deg/s)."""
        bounds = [limit / abs(speed) for speed, limit in zip(speeds, (self.linear, self.angular),
                                                             strict=True) if abs(speed) > 1e-9]
        return min(bounds) if bounds else math.inf

    def accelerations(self, speeds: Pair) -> tuple[int, int]:
        """SETA and SETRA for one profile over both axes, in whole units rounded up (each
        axis then reaches its speed in time), at most the ramps; an axis that does not move
        keeps the robot's full ramp."""
        rate = self.rate(speeds)

        def axis(speed: float, limit: float) -> int:
            if abs(speed) <= 1e-9 or not math.isfinite(rate):
                return round(limit)
            return max(1, min(round(limit), math.ceil(rate * abs(speed) - 1e-9)))

        return axis(speeds[0], self.linear), axis(speeds[1], self.angular)

    def ramp_time(self, speeds: Pair) -> float:
        """s the common profile takes from rest to ``speeds``."""
        rate = self.rate(speeds)
        return 1.0 / rate if math.isfinite(rate) else 0.0


def cycles_for(travel: Pair, duration: float, cycle: float, tops: Pair,
               ramps: Ramps | None) -> list[tuple[int, int]]:
    """The whole-unit speeds, cycle by cycle, that travel ``travel`` (units times s on each
    axis) along one arc: as many cycles as ``duration`` takes (at least one), more if the
    speeds would pass ``tops`` or the ramps could not reach them within the hold.

    Each axis holds one speed, but for the cycles one unit off that make its sum exact,
    spread evenly and mirrored between the ends of the ramps: each step up to one of them
    loses what the step down from it gains, once the ramp to the speed is over (more cycles
    if need be), and the arc's ratio holds to a unit all along."""
    if travel == (0.0, 0.0):
        return []
    units = [distance / cycle for distance in travel]  # unit-cycles to go on each axis
    n = max(1, round(duration / cycle))
    for distance, top in zip(travel, tops, strict=True):
        n = max(n, math.ceil(abs(distance) / (top * cycle) - 1e-9))
    if ramps is not None:  # the ramp to v = d / (n c) takes v / a: at most the hold, n c
        for distance, limit in zip(travel, (ramps.linear, ramps.angular), strict=True):
            if distance:
                n = max(n, math.ceil(math.sqrt(abs(distance) / (limit * cycle**2)) - 1e-9))
    least = n
    while True:
        axes = [_level(total, n) for total in units]
        ramp = ramps.ramp_time((axes[0][0], axes[1][0])) if ramps is not None else 0.0
        edge = math.ceil(ramp / cycle - 1e-9)  # cycles the ramp to the level takes
        blocks = max(block for _, _, block in axes)
        if blocks == 0 or blocks <= n - 2 * edge or n >= 4 * least + 4:
            break
        n += 1
    columns = [_profile(level, off, block, n, edge) for level, off, block in axes]
    plan = list(zip(columns[0], columns[1], strict=True))
    return plan if any(speed != (0, 0) for speed in plan) else []


def _level(total: float, n: int) -> tuple[int, int, int]:
    """The speed for n cycles to sum to ``total`` (rounded): a level, the unit (+1, -1 or
    0) some cycles are off it by, and how many, the fewer of the two choices."""
    whole = round(total)
    low, extra = divmod(whole, n)
    if extra == 0:
        return low, 0, 0
    if extra <= n - extra:
        return low, 1, extra
    return low + 1, -1, n - extra


def _profile(level: int, off: int, block: int, n: int, edge: int) -> list[int]:
    """The level for n cycles, ``block`` of them one unit off, spread evenly and mirrored
    over the cycles between the ramps' ends (``edge`` cycles from either end)."""
    speeds = [level] * n
    inside = max(n - 2 * edge, block)
    first = (n - inside) // 2
    for j in range(block):
        speeds[first + math.floor((j + 0.5) * inside / block)] += off
    return speeds


@dataclass(eq=False)  # a move is itself, whatever its fields
class Move:
    seq: int
    u: Pair  # the command's inputs
    duration: float = 0.0
    until: float | None = None  # a move that ends at an instant, at the speeds it has
    want: Pair = (0.0, 0.0)  # the travel, in units times s
    plan: deque[tuple[int, int]] = field(default_factory=deque)
    start: Pair | None = None  # the odometry when it began
    phase: Literal["drive", "settle"] = "drive"
    exact: bool = True  # a timed move: its travel is what is checked on odometry
    settling_since: float = 0.0
    moved: bool = False
    corrections: int = 0
    peak: tuple[int, int] | None = None  # the speeds last sent for it
    sender: str = ""  # the command's, echoed in its MotionDone


@dataclass
class Cycle:
    """What one cycle sends and reports."""

    speeds: tuple[int, int]
    accelerations: tuple[int, int] | None  # None: the robot's full ramps
    done: list[MotionDone]


@dataclass
class MoveSchedule:
    """The moves the robot is to make, cycle by cycle, from the commands so far.

    A timed move starts at the cycle after the one before it ends, and is reported done once
    settled; one followed at once by another is reported when the next begins. One given
    with ``until`` replaces what is pending and is held at its speeds up to the cycle nearest
    that instant. A command without a duration is held until the next one, for at most
    ``watchdog`` s. Axes are whatever the driver sends (VEL's mm/s and RVEL's deg/s, or
    VEL2's wheel units): ``to_units`` turns (u1, u2) into them.
    """

    cycle: float = 0.1  # s between SIPs
    watchdog: float = 1.0
    shaped: bool = True  # False: the speeds go out as they are, for whole cycles
    ramps: Ramps | None = None  # the robot's, once known: moves are planned within them
    tops: Pair = (1500.0, 300.0)  # the most each axis may be sent
    tolerance: Pair = (2.0, 0.2)  # of the odometry, per axis (units times s)
    corrections: int = 2
    settle_timeout: float = 1.0
    to_units: tuple[Pair, Pair] = ((1000.0, 0.0), (0.0, math.degrees(1.0)))
    moves: deque[Move] = field(default_factory=deque)
    hold: tuple[int, int] = (0, 0)
    last_command: float = 0.0
    ended: set[int] = field(default_factory=set)
    watchdog_stops: int = 0
    unsettled: int = 0  # moves reported done without a SIP that showed them settled
    why_unsettled: str = ""  # of the last of them
    lost: int = 0  # moves no SIP showed, made again
    corrected: int = 0  # corrections driven
    short: int = 0  # moves left off their travel by more than the tolerance

    def command(self, message: VelocityCommand, now: float) -> None:
        self.last_command = now
        if message.until is not None:
            if message.seq in self.ended:
                return
            current = self.moves[0] if self.moves else None
            if current is not None and current.seq == message.seq and not current.exact:
                if current.phase == "drive":  # a correction of the stop still to come
                    current.u, current.until = (message.u1, message.u2), message.until
                return  # stopped already: settling, as good as the corrected stop
            self.moves.clear()
            self.moves.append(Move(message.seq, (message.u1, message.u2), until=message.until,
                                   exact=False, sender=message.sender))
        elif message.duration > 0:
            self.moves.append(Move(message.seq, (message.u1, message.u2), message.duration,
                                   sender=message.sender))
        else:
            self.moves.clear()
            self.hold = self._whole(self._units((message.u1, message.u2)))

    def _units(self, u: Pair) -> Pair:
        (a, b), (c, d) = self.to_units
        return a * u[0] + b * u[1], c * u[0] + d * u[1]

    @staticmethod
    def _whole(speeds: Pair) -> tuple[int, int]:
        return round(speeds[0]), round(speeds[1])

    def stop(self) -> list[int]:
        """Drop every pending move and the held command; the seqs of the moves dropped."""
        cut = [move.seq for move in self.moves]
        self.moves.clear()
        self.hold = (0, 0)
        return cut

    def cycle_at(self, now: float, odometry: Pair, still: bool) -> Cycle:
        """The cycle a SIP opens: ``odometry`` the travel so far on each axis (units times
        s), ``still`` whether this SIP shows the robot at rest where the one before did."""
        done: list[MotionDone] = []
        if self.moves and self.moves[0].start is not None:
            self.moves[0].moved = self.moves[0].moved or not still
        while self.moves:
            move = self.moves[0]
            if move.start is None:
                self._begin(move, odometry)
            if move.until is not None:
                if now + self.cycle / 2 < move.until:
                    move.peak = self._whole(self._units(move.u))
                    return Cycle(move.peak, None, done)
                move.until, move.plan = None, deque()
            if move.phase == "drive":
                if move.plan:
                    return self._drive(move, done)
                if len(self.moves) > 1:  # the next one goes on from here
                    done.append(self._end(move, now))
                    continue
                move.phase, move.settling_since = "settle", now + self._coast(move)
                return Cycle((0, 0), self._accelerations(move), done)
            if still and (move.moved or move.want == (0.0, 0.0)):
                if self._correct(move, odometry):
                    return self._drive(move, done)
                done.append(self._end(move, now))
                continue
            if now - move.settling_since > self.settle_timeout:
                if still and not move.moved and self._correct(move, odometry):
                    self.lost += 1  # a pulse the firmware never took: made again
                    return self._drive(move, done)
                self.unsettled += 1
                self.why_unsettled = (f"move {move.seq}: " + (
                    "the robot was seen moving, then never still" if move.moved
                    else "no SIP showed it move"))
                done.append(self._end(move, now))
                continue
            return Cycle((0, 0), self._accelerations(move), done)
        if self.hold != (0, 0) and now - self.last_command > self.watchdog:
            self.hold = (0, 0)
            self.watchdog_stops += 1
        return Cycle(self.hold, None, done)

    def _drive(self, move: Move, done: list[MotionDone]) -> Cycle:
        """The move's next cycle of its plan."""
        move.peak = move.plan.popleft()
        return Cycle(move.peak, self._accelerations(move), done)

    def _begin(self, move: Move, odometry: Pair) -> None:
        move.start = odometry
        self.hold = (0, 0)
        if move.until is not None:
            return
        u = self._units(move.u)
        move.want = (u[0] * move.duration, u[1] * move.duration)
        move.plan = deque(self._plan(move.want, move.duration, u))
        if not move.plan:  # less than the robot can make: nothing to wait for
            move.want = (0.0, 0.0)

    def _plan(self, travel: Pair, duration: float, speeds: Pair) -> list[tuple[int, int]]:
        if not self.shaped:  # as they are: the speeds, for the cycles nearest the duration
            if speeds == (0.0, 0.0):
                return []
            return [self._whole(speeds)] * max(1, round(duration / self.cycle))
        return cycles_for(travel, duration, self.cycle, self.tops, self.ramps)

    def _correct(self, move: Move, odometry: Pair) -> bool:
        """Plan what the odometry shows is left of the move's travel, if beyond the
        tolerance and a correction is left; count a move left short otherwise."""
        if move.start is None or not move.exact or not self.shaped:
            return False
        left = tuple(w - (o - s) for w, o, s in zip(move.want, odometry, move.start,
                                                    strict=True))
        if all(abs(e) <= t for e, t in zip(left, self.tolerance, strict=True)):
            return False
        # slow enough that a cycle's travel is within the tolerance (or one unit): a packet
        # a cycle late, which made what is corrected, then costs no more than that. At most
        # SLOW_CORRECTION slower than the move's own speeds: a move the firmware never took
        # is made again at about its pace, and what its stop leaves is corrected slowly
        cycles = max(math.ceil(abs(e) / max(t, self.cycle) - 1e-9)
                     for e, t in zip(left, self.tolerance, strict=True))
        own = move.duration * max((abs(e) / abs(w) for e, w in zip(left, move.want, strict=True)
                                   if abs(w) > 1e-9), default=0.0)
        duration = max(own, min(cycles * self.cycle, own + SLOW_CORRECTION))
        plan = (cycles_for((left[0], left[1]), duration, self.cycle, self.tops, self.ramps)
                if move.corrections < self.corrections else [])
        if not plan:
            self.short += 1
            return False
        move.corrections += 1
        self.corrected += 1
        move.plan, move.phase, move.moved = deque(plan), "drive", False
        return True

    def _end(self, move: Move, now: float) -> MotionDone:
        self.moves.popleft()
        self.ended.add(move.seq)
        return MotionDone(seq=move.seq, stamp=now, sender=move.sender)

    def _coast(self, move: Move) -> float:
        """s the robot takes to slow down to rest from the move's speeds."""
        if self.ramps is None or not move.peak:
            return 0.0
        return max(abs(move.peak[0]) / self.ramps.linear, abs(move.peak[1]) / self.ramps.angular)

    def _accelerations(self, move: Move) -> tuple[int, int] | None:
        """SETA and SETRA for the move's arc (its first cycle's ratio of speeds)."""
        if self.ramps is None or not self.shaped or not move.exact:
            return None
        return self.ramps.accelerations(self._units(move.u))
