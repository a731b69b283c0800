"""The components the transport benchmark deploys: a pinging source and an echoing sink."""

from __future__ import annotations

import threading
import time

from zccm import Component, EventSink, EventSource, Facet, Interface, Message, Receptacle


class Blob(Message):
    """An opaque payload: it travels as its own bytes."""

    data: bytes


class Image(Message):
    """A raw camera frame with its geometry in the header."""

    width: int
    height: int
    encoding: str = "rgb8"
    data: bytes


class Pose(Message):
    """A small structured message, JSON on the wire."""

    stamp: float
    x: float
    y: float
    theta: float


class Ping(Interface):
    def ping(self, n: int) -> int: ...


class Counter:
    """Counts arrivals and notes when the first and the expected last one came."""

    def __init__(self) -> None:
        self.expected = 0
        self.count = 0
        self.first = 0.0
        self.last = 0.0
        self.done = threading.Event()

    def arrive(self) -> None:
        now = time.perf_counter()
        if self.count == 0:
            self.first = now
        self.count += 1
        if self.count == self.expected:
            self.last = now
            self.done.set()


class BenchSource(Component):
    blob = EventSource(Blob)
    image = EventSource(Image)
    pose = EventSource(Pose)
    blob_back = EventSink(Blob)
    image_back = EventSink(Image)
    pose_back = EventSink(Pose)
    pinger = Receptacle(Ping, timeout=5.0)

    def configure(self) -> None:
        self.returned = threading.Event()

    def on_blob_back(self, message: Blob) -> None:
        self.returned.set()

    def on_image_back(self, message: Image) -> None:
        self.returned.set()

    def on_pose_back(self, message: Pose) -> None:
        self.returned.set()


class BenchSink(Component):
    class Attributes(Component.Attributes):
        echo: bool = False

    blob = EventSink(Blob)
    image = EventSink(Image)
    pose = EventSink(Pose)
    blob_echo = EventSource(Blob)
    image_echo = EventSource(Image)
    pose_echo = EventSource(Pose)
    pinger = Facet(Ping)

    def configure(self) -> None:
        self.counter = Counter()
        self.ages: list[float] | None = None  # a pose's age on arrival, when tools ask

    def on_blob(self, message: Blob) -> None:
        self.counter.arrive()
        if self.attributes.echo:
            self.blob_echo.push(message)

    def on_image(self, message: Image) -> None:
        self.counter.arrive()
        if self.attributes.echo:
            self.image_echo.push(message)

    def on_pose(self, message: Pose) -> None:
        self.counter.arrive()
        if self.ages is not None:
            self.ages.append(time.time() - message.stamp)
        if self.attributes.echo:
            self.pose_echo.push(message)

    def ping(self, n: int) -> int:
        return n + 1
