"""Small components the framework tests deploy: real types in a real module beside the plans."""

from __future__ import annotations

import json
import time

from zccm import Component, EventSink, EventSource, Facet, Interface, Message, Receptacle, periodic
from zccm.errors import CallError
from zccm.interfaces.thesis import MotionDone, Pose2D, SensorObservation, Simulator, VelocityCommand


class Count(Message):
    n: int
    text: str = ""


class Frame(Message):
    width: int
    height: int
    data: bytes


class Other(Message):
    value: float


class Arithmetic(Interface):
    def add(self, a: float, b: float) -> float: ...

    def divide(self, a: float, b: float) -> float: ...

    def slow(self, seconds: float) -> str: ...


class Echoer(Interface):
    def echo(self, text: str) -> str: ...


class Talker(Component):
    """Counts up at `rate` Hz."""

    class Attributes(Component.Attributes):
        rate: float = 20.0
        limit: int = 0

    count = EventSource(Count)

    def configure(self) -> None:
        self.n = 0

    @periodic("rate")
    def tick(self) -> None:
        self.n += 1
        self.count.push(Count(n=self.n, text="hello"))
        if self.attributes.limit and self.n >= self.attributes.limit:
            self.finish({"sent": self.n})


class Listener(Component):
    """Remembers what it heard, and when (on the deployment clock); writes both to out_dir
    on passivate."""

    class Attributes(Component.Attributes):
        crash_at: int = 0
        expect: int = 0

    count = EventSink(Count)
    frame = EventSink(Frame)

    finite = False

    def configure(self) -> None:
        self.heard: list[int] = []
        self.heard_at: list[float] = []

    def on_count(self, message: Count) -> None:
        if self.attributes.crash_at and message.n == self.attributes.crash_at:
            raise RuntimeError(f"crash on message {message.n}")
        self.heard.append(message.n)
        self.heard_at.append(self.now())
        if self.attributes.expect and len(self.heard) >= self.attributes.expect:
            self.finish({"heard": len(self.heard)})

    def on_frame(self, message: Frame) -> None:
        self.heard.append(len(message.data))

    def passivate(self) -> None:
        (self.out_dir / f"{self.name}.json").write_text(json.dumps(self.heard))
        (self.out_dir / f"{self.name}.at.json").write_text(json.dumps(self.heard_at))


class Laggard(Component):
    """A slow handler on a latest-only sink: it hears the newest count, never a backlog."""

    class Attributes(Component.Attributes):
        work: float = 0.02  # s of wall time per event

    count = EventSink(Count, latest_only=True)
    finite = False

    def configure(self) -> None:
        self.heard: list[int] = []

    def on_count(self, message: Count) -> None:
        self.heard.append(message.n)
        time.sleep(self.attributes.work)

    def passivate(self) -> None:
        (self.out_dir / f"{self.name}.json").write_text(json.dumps(self.heard))


class Clocked(Message):
    t: float


class Ticker(Component):
    """Pushes the sim time it sent at, once per clock tick."""

    clocked = EventSource(Clocked)
    finite = False

    @periodic(100)
    def tick(self) -> None:
        self.clocked.push(Clocked(t=self.now()))


class Straggler(Component):
    """Slower than the clock's rate lets it be: records the sim-time age of what it handles."""

    class Attributes(Component.Attributes):
        work: float = 0.002  # s of wall time per event

    clocked = EventSink(Clocked)
    finite = False

    def configure(self) -> None:
        self.ages: list[float] = []

    def on_clocked(self, message: Clocked) -> None:
        self.ages.append(self.now() - message.t)
        time.sleep(self.attributes.work)

    def passivate(self) -> None:
        (self.out_dir / f"{self.name}.json").write_text(json.dumps(self.ages))


class Calculator(Component):
    arithmetic = Facet(Arithmetic)

    def add(self, a: float, b: float) -> float:
        return a + b

    def divide(self, a: float, b: float) -> float:
        return a / b

    def slow(self, seconds: float) -> str:
        self.sleep(seconds)
        return "done"


class Caller(Component):
    """Exercises a receptacle from run() and reports every outcome."""

    arithmetic = Receptacle(Arithmetic, timeout=1.0)
    finite = True

    def run(self) -> None:
        outcomes: dict[str, object] = {}
        for name, call in (("add", lambda: self.arithmetic.add(2, 3)),
                           ("divide", lambda: self.arithmetic.divide(1, 0)),
                           ("slow", lambda: self.arithmetic.slow(3.0, timeout=0.3))):
            try:
                outcomes[name] = call()
            except CallError as exc:
                outcomes[name] = type(exc).__name__ + ": " + str(exc)
        self.finish(outcomes)


class Verdict(Component):
    """Finishes at once with the result its plan gives: a run that reports its own failure,
    as the thesis's Experiment does when the robot ends too far away."""

    class Attributes(Component.Attributes):
        success: bool = True

    finite = True

    def run(self) -> None:
        self.finish({"success": self.attributes.success})


class Unbound(Component):
    echo = Receptacle(Echoer)
    finite = True

    def run(self) -> None:
        try:
            self.echo.echo("x")
        except CallError as exc:
            self.finish({"error": type(exc).__name__})


class Oddball(Component):
    """Publishes a message of another type on purpose."""

    other = EventSource(Other)

    @periodic(10)
    def tick(self) -> None:
        self.other.push(Other(value=1.0))


class Progressing(Component):
    finite = True

    class Attributes(Component.Attributes):
        steps: int = 5

    def run(self) -> None:
        for i in range(self.attributes.steps):
            self.progress(i + 1, self.attributes.steps, text="working")
            self.sleep(0.05)
        self.finish({"steps": self.attributes.steps, "sim_now": self.now()})


class Observer(Component):
    """Counts the thesis's observations and poses it is sent: a target for replays."""

    observation = EventSink(SensorObservation)
    pose = EventSink(Pose2D)

    def configure(self) -> None:
        self.counts = {"observation": 0, "pose": 0}

    def on_observation(self, message: SensorObservation) -> None:
        self.counts["observation"] += 1

    def on_pose(self, message: Pose2D) -> None:
        self.counts["pose"] += 1

    def passivate(self) -> None:
        (self.out_dir / f"{self.name}.json").write_text(json.dumps(self.counts))


class Commander(Component):
    """Keeps a robot driving forward with held commands, as a controller does."""

    class Attributes(Component.Attributes):
        speed: float = 0.3
        rate: float = 20.0

    command = EventSource(VelocityCommand)

    @periodic("rate")
    def tick(self) -> None:
        self.command.push(VelocityCommand(stamp=self.now(), u1=self.attributes.speed, u2=0.0))


class Mover(Component):
    """Drives a list of timed moves one after the other; reports where the robot ended."""

    finite = True

    class Attributes(Component.Attributes):
        moves: list[tuple[float, float, float]] = []  # (u1, u2, duration)
        start: tuple[float, float, float] | None = None  # teleported there first
        hold_for: float = 0.0  # then holds a command this long, for the watchdog

    command = EventSource(VelocityCommand)
    motion_done = EventSink(MotionDone)
    pose = EventSink(Pose2D)
    world = EventSink(Pose2D)  # the simulator's true pose, where there is one
    simulator = Receptacle(Simulator, timeout=5.0)

    def configure(self) -> None:
        self.done: dict[int, float] = {}
        self.odometry: Pose2D | None = None
        self.truth: Pose2D | None = None

    def on_world(self, message: Pose2D) -> None:
        self.truth = message

    def on_motion_done(self, message: MotionDone) -> None:
        self.done[message.seq] = message.stamp

    def on_pose(self, message: Pose2D) -> None:
        self.odometry = message

    def run(self) -> None:
        self.wait_for(lambda: self.odometry is not None, timeout=30)
        if self.attributes.start is not None:
            self.simulator.teleport(*self.attributes.start)
            self.sleep(0.3)
        sent = []
        for seq, (u1, u2, duration) in enumerate(self.attributes.moves, start=1):
            sent.append(self.now())
            self.command.push(VelocityCommand(stamp=self.now(), u1=u1, u2=u2,
                                              duration=duration, seq=seq))
            if not self.wait_for(lambda s=seq: s in self.done, timeout=duration + 10):
                raise TimeoutError(f"move {seq} was never reported done")
        self.sleep(0.5)  # two SIPs after the last move: the odometry has it
        if self.attributes.hold_for:
            self.command.push(VelocityCommand(stamp=self.now(), u1=0.2, u2=0.0))
            self.sleep(self.attributes.hold_for)
        truth = self.simulator.truth()
        odometry, world = self.odometry, self.truth
        assert odometry is not None
        self.finish({"took": [self.done[s] - sent[s - 1] for s in sorted(self.done)],
                     "truth": [truth.x, truth.y, truth.theta],
                     "odometry": [odometry.x, odometry.y, odometry.theta],
                     "world": None if world is None else [world.x, world.y, world.theta]})


class Painter(Component):
    """Frames of one grey level each, pushed by the test: shared memory's source."""

    class Attributes(Component.Attributes):
        width: int = 640
        height: int = 480

        @property
        def frame_bytes(self) -> int:
            return self.width * self.height * 3

    frame = EventSource(Frame, max_bytes="frame_bytes")

    def paint(self, level: int, scale: int = 1) -> None:
        a = self.attributes
        self.frame.push(Frame(width=a.width, height=a.height,
                              data=bytes([level % 256]) * (a.frame_bytes * scale)))


class FrameChecker(Component):
    """Notes each frame's grey level, or -1 for one whose bytes are not all the same."""

    frame = EventSink(Frame)

    def configure(self) -> None:
        self.levels: list[int] = []

    def on_frame(self, message: Frame) -> None:
        data = message.data
        uniform = data == data[:1] * len(data)
        self.levels.append(data[0] if uniform else -1)


class Burster(Component):
    """Pushes as fast as it can, when the test says or, with ``burst``, that many counts
    ``every`` times a second: the source of batches."""

    class Attributes(Component.Attributes):
        every: float = 1.0  # Hz
        burst: int = 0  # 0: only when the test calls burst()

    count = EventSource(Count)
    frame = EventSource(Frame)

    @periodic("every")
    def fire(self) -> None:
        if self.attributes.burst:
            self.burst(self.attributes.burst)

    def burst(self, messages: int, frame_bytes: int = 0) -> None:
        """Counts 1..messages, or, with ``frame_bytes``, frames numbered by their width."""
        for n in range(1, messages + 1):
            if frame_bytes:
                self.frame.push(Frame(width=n, height=1, data=bytes(frame_bytes)))
            else:
                self.count.push(Count(n=n))


class Tally(Component):
    """Notes every count and every frame's width, in the order they came."""

    count = EventSink(Count)
    frame = EventSink(Frame)

    def configure(self) -> None:
        self.counts: list[int] = []
        self.frames: list[int] = []

    def on_count(self, message: Count) -> None:
        self.counts.append(message.n)

    def on_frame(self, message: Frame) -> None:
        self.frames.append(message.width)
