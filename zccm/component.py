"""The Component base class: attributes, ports, periodic work, clock and lifecycle hooks.

A component is written as if it were alone: handlers and timers of one instance never run
concurrently (the container gives each instance one executor thread). A component that
wants a sequential script (an experiment protocol) defines ``run()``, which the container
starts on a thread of its own after activation; ``sleep()`` there follows the deployment
clock and raises ``Stopped`` when the instance is passivated.
"""

from __future__ import annotations

import inspect
import logging
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from pydantic import BaseModel, ConfigDict

from .clock import Clock, WallClock
from .errors import Stopped
from .interface import Operation
from .ports import (
    EventSink,
    EventSource,
    Facet,
    OutPort,
    Port,
    Receptacle,
    ReceptacleProxy,
    Recorder,
)

F = TypeVar("F", bound=Callable[..., Any])


def periodic(rate: float | str) -> Callable[[F], F]:
    """Run the method periodically: ``rate`` in Hz, or the name of an attribute holding it."""

    def mark(fn: F) -> F:
        fn._zccm_rate = rate  # type: ignore[attr-defined]
        return fn

    return mark


class Context:
    """What an instance gets from its host. This default runs detached, for unit tests."""

    def __init__(
        self,
        name: str = "detached",
        node: str = "local",
        deployment: str = "detached",
        clock: Clock | None = None,
        out_dir: Path | None = None,
    ) -> None:
        self.name = name
        self.node = node
        self.deployment = deployment
        self.clock = clock or WallClock()
        self.out_dir = out_dir or Path.cwd()
        self.stop = threading.Event()
        self.results: list[Any] = []
        self.progress_reports: list[tuple[float, float, str]] = []

    def source_sender(self, port: EventSource[Any]) -> Callable[[Any], None]:
        return Recorder()

    def receptacle_invoker(
        self, port: Receptacle[Any]
    ) -> Callable[[Operation, bytes, float], bytes] | None:
        return None

    def report_finish(self, result: Any) -> None:
        self.results.append(result)

    def report_progress(self, done: float, total: float, text: str) -> None:
        self.progress_reports.append((done, total, text))


class Component:
    """Base of every component type. Subclasses declare ports and an ``Attributes`` model."""

    class Attributes(BaseModel):
        model_config = ConfigDict(extra="forbid", validate_assignment=True)

    # Whether `zccm launch` waits for this instance to call finish() before it exits.
    finite: ClassVar[bool] = False

    __ports__: ClassVar[dict[str, Port]] = {}
    __periodic__: ClassVar[dict[str, float | str]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        ports: dict[str, Port] = {}
        for klass in reversed(cls.__mro__):
            ports.update({k: v for k, v in vars(klass).items() if isinstance(v, Port)})
        cls.__ports__ = ports
        cls.__periodic__ = {
            name: fn._zccm_rate
            for name, fn in inspect.getmembers(cls, inspect.isfunction)
            if hasattr(fn, "_zccm_rate")
        }
        for port in ports.values():
            if isinstance(port, EventSink) and not callable(getattr(cls, port.handler_name, None)):
                raise TypeError(
                    f"{cls.__qualname__}: sink '{port.name}' needs a handler"
                    f" method '{port.handler_name}' (or @{port.name}.handler)"
                )
            if isinstance(port, Facet):
                missing = [op for op in port.type.operations() if not hasattr(cls, op)]
                if missing:
                    raise TypeError(
                        f"{cls.__qualname__}: facet '{port.name}' ({port.type_name})"
                        f" lacks operations: {', '.join(missing)}"
                    )

    def __init__(self, attributes: BaseModel | dict[str, Any] | None = None,
                 context: Context | None = None) -> None:
        if not isinstance(attributes, self.Attributes):
            attributes = self.Attributes.model_validate(attributes or {})
        self.attributes = attributes
        self.context = context or Context(name=type(self).__name__)
        self.log = logging.getLogger(f"zccm.{self.context.name}")
        self._bindings: dict[str, Any] = {}
        for name, port in self.__ports__.items():
            if isinstance(port, EventSource):
                self._bindings[name] = OutPort(port, self.context.source_sender(port))
            elif isinstance(port, Receptacle):
                invoker = self.context.receptacle_invoker(port)
                self._bindings[name] = ReceptacleProxy(port, invoker)
            else:
                self._bindings[name] = port

    # -- introspection -------------------------------------------------------------------
    @classmethod
    def ports(cls) -> dict[str, Port]:
        return cls.__ports__

    @classmethod
    def type_name(cls) -> str:
        return f"{cls.__module__}:{cls.__qualname__}"

    # -- what a component calls ----------------------------------------------------------
    @property
    def name(self) -> str:
        return self.context.name

    @property
    def out_dir(self) -> Path:
        return self.context.out_dir

    @property
    def stopping(self) -> bool:
        return self.context.stop.is_set()

    def now(self) -> float:
        return self.context.clock.now()

    def sleep(self, seconds: float) -> None:
        """Sleep on the deployment clock; raises Stopped if the instance stops meanwhile."""
        clock = self.context.clock
        if not clock.wait_until(clock.now() + seconds, self.context.stop):
            raise Stopped(f"{self.name} is stopping")

    def wait_for(self, condition: Callable[[], bool], timeout: float | None = None,
                 poll: float = 0.005) -> bool:
        """Wait (in clock time) until condition() holds; False on timeout."""
        deadline = None if timeout is None else self.now() + timeout
        while not condition():
            if deadline is not None and self.now() >= deadline:
                return False
            self.sleep(poll)
        return True

    def finish(self, result: Any = None) -> None:
        """Declare this instance's work done, with a JSON-able result for the launcher."""
        self.context.report_finish(result)

    def progress(self, done: float, total: float, text: str = "") -> None:
        self.context.report_progress(done, total, text)

    # -- lifecycle hooks (override what you need) ----------------------------------------
    def configure(self) -> None:
        """Allocate resources; ports are wired but no event is delivered yet."""

    def activate(self) -> None:
        """Start working: events, timers and run() begin after this returns."""

    def passivate(self) -> None:
        """Stop working; may be activated again."""

    def remove(self) -> None:
        """Release everything; the instance is not used again."""

    def attributes_changed(self, names: set[str]) -> None:
        """Called after attributes were set while the instance lives."""
