"""The Component base class: attributes, ports, periodic work, clock and lifecycle hooks.

A component is written as if it were alone: its handlers, timers, facet operations and
lifecycle hooks never run concurrently (they all hold its executor's lock,
zccm/runtime/executor.py).
A component that wants a sequential script (an experiment protocol) defines ``run()``, which
starts on a thread of its own after activation and does not hold that lock: it pushes, calls
receptacles, sleeps on the deployment clock (``Stopped`` when the instance is passivated) and
finishes, all of which are safe from any thread; to read state that handlers write, it takes
``with self.exclusive():`` for as short as it can.
"""

from __future__ import annotations

import inspect
import logging
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from pydantic import BaseModel, ConfigDict

from zccm.errors import Stopped
from zccm.model.clock import Clock, WallClock
from zccm.model.interface import Operation
from zccm.model.message import Message
from zccm.model.ports import (
    EventSink,
    EventSource,
    Facet,
    OutPort,
    Port,
    Receptacle,
    ReceptacleProxy,
)

F = TypeVar("F", bound=Callable[..., Any])
TIMER_RATES = (1e-6, 1e6)  # Hz: a period of at most 11.6 days, at least a microsecond
Send = Callable[[Any], None]
Invoke = Callable[[Operation, bytes, float], bytes]


def periodic(rate: float | str) -> Callable[[F], F]:
    """Run the method periodically: ``rate`` in Hz, or the name of an attribute holding it."""

    def mark(fn: F) -> F:
        fn._zccm_rate = rate  # type: ignore[attr-defined]
        return fn

    return mark


class Context:
    """What an instance gets from its host: names, clock, folder, and its ports' transport.

    ``senders`` and ``invokers`` are the transport of source ports and receptacles, by port
    name, made by the host before the component. Without them the component runs detached,
    for unit tests: what each source port pushed is kept in ``outputs[port]``, what it
    finished with in ``results``, what it rejected in ``rejected``, and receptacles are not
    connected.
    """

    def __init__(
        self, *,
        name: str = "detached",
        node: str = "local",
        deployment: str = "detached",
        clock: Clock | None = None,
        out_dir: Path | None = None,
        senders: dict[str, Send] | None = None,
        invokers: dict[str, Invoke] | None = None,
    ) -> None:
        self.name = name
        self.node = node
        self.deployment = deployment
        self.clock = clock or WallClock()
        self.out_dir = out_dir or Path.cwd()
        self.stop = threading.Event()
        self.senders = senders or {}
        self.invokers = invokers or {}
        self.outputs: dict[str, list[Message]] = {}
        self.results: list[Any] = []
        self.progress_reports: list[tuple[float, float, str]] = []
        self.rejected: list[tuple[str, str]] = []
        self.lock = threading.Lock()

    def sender(self, port: EventSource[Any]) -> Send:
        send = self.senders.get(port.name)
        if send is None:
            return self.outputs.setdefault(port.name, []).append
        return send

    def invoker(self, port: Receptacle[Any]) -> Invoke | None:
        return self.invokers.get(port.name)

    def report_finish(self, result: Any) -> None:
        self.results.append(result)

    def report_progress(self, done: float, total: float, text: str) -> None:
        self.progress_reports.append((done, total, text))

    def report_rejected(self, port: str, reason: str) -> None:
        self.rejected.append((port, reason))


class Component:
    """Base of every component type. Subclasses declare ports and an ``Attributes`` model."""

    class Attributes(BaseModel):
        # nan and infinity are never a setting: a rate of inf spins, a gain of nan poisons
        model_config = ConfigDict(extra="forbid", validate_assignment=True,
                                  allow_inf_nan=False)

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
            if isinstance(port, EventSource) and isinstance(port.max_bytes, str) and not (
                    port.max_bytes in cls.Attributes.model_fields
                    or hasattr(cls.Attributes, port.max_bytes)):
                raise TypeError(f"{cls.__qualname__}: source '{port.name}' has"
                                f" max_bytes='{port.max_bytes}', not an attribute of its"
                                " Attributes")
        _check_operations(cls, [p for p in ports.values() if isinstance(p, Facet)])

    def __init__(self, attributes: BaseModel | dict[str, Any] | None = None,
                 context: Context | None = None) -> None:
        if not isinstance(attributes, self.Attributes):
            attributes = self.Attributes.model_validate(attributes or {})
        self.attributes = attributes
        self.context = context or Context(name=type(self).__name__)
        self.log = logging.getLogger(f"zccm.{self.context.name}")
        # What a port is on this instance goes in its __dict__, where an attribute lookup
        # finds it before the port's descriptor: no Python call per push.
        for name, port in self.__ports__.items():
            if isinstance(port, EventSource):
                self.__dict__[name] = OutPort(port, self.context.sender(port))
            elif isinstance(port, Receptacle):
                self.__dict__[name] = ReceptacleProxy(port, self.context.invoker(port))
            else:
                self.__dict__[name] = port

    # -- introspection -------------------------------------------------------------------
    @classmethod
    def ports(cls) -> dict[str, Port]:
        return cls.__ports__

    @classmethod
    def attribute_problems(cls, attributes: BaseModel) -> list[tuple[str, str]]:
        """(attribute, problem) for values valid in type but not in meaning: the rate of a
        ``@periodic`` timer is within ``TIMER_RATES`` (a timer at 1e-300 Hz would never fire
        again). Checked in plans and at `config set`."""
        problems = []
        low, high = TIMER_RATES
        for rate in cls.__periodic__.values():
            if isinstance(rate, str) and not low <= float(getattr(attributes, rate)) <= high:
                problems.append((rate, f"the rate of a timer, in Hz, must be from {low:g} to"
                                       f" {high:g} (got {getattr(attributes, rate)!r})"))
        return problems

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

    def exclusive(self) -> threading.Lock:
        """The executor's lock, for a ``run()`` script that reads or writes what handlers
        do: ``with self.exclusive(): ...``; never sleep or call a receptacle inside it."""
        return self.context.lock

    def sleep(self, seconds: float) -> None:
        """Sleep on the deployment clock; raises Stopped if the instance stops meanwhile."""
        clock = self.context.clock
        if not clock.wait_until(clock.now() + seconds, self.context.stop):
            raise Stopped(f"{self.name} is stopping")

    def wait_for(self, condition: Callable[[], bool], *, timeout: float | None = None,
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

    def progress(self, done: float, total: float, *, text: str = "") -> None:
        self.context.report_progress(done, total, text)

    def reject(self, port: EventSink[Any], reason: str) -> None:
        """Drop a message that arrived well formed but is not for this instance, such as
        the answer to a request another instance made: counted and logged with the
        framework's own drops, so a stray or forged message is seen, never acted on."""
        self.context.report_rejected(port.name, reason)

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


def _check_operations(cls: type[Component], facets: list[Facet[Any]]) -> None:
    """Every operation of every facet binds to one method of the class, and never by
    accident: an operation named like a framework method (``configure``, ``sleep``, ...) or
    shared by two facets must be bound with ``@facet.operation(name)``."""
    reserved = set(dir(Component))
    owners: dict[str, list[str]] = {}
    for facet in facets:
        for op in facet.type.operations():
            if op not in facet.bound:
                owners.setdefault(op, []).append(facet.name)
    for facet in facets:
        facet_name = f"{cls.__qualname__}: facet '{facet.name}' ({facet.type_name})"
        for op in facet.type.operations():
            how = f"bind it with @{facet.name}.operation({op!r}) on a method of another name"
            if op not in facet.bound and op in reserved:
                raise TypeError(f"{facet_name} operation '{op}' has the name of a framework "
                                f"method; {how}")
            if op not in facet.bound and len(owners[op]) > 1:
                others = ", ".join(f for f in owners[op] if f != facet.name)
                raise TypeError(f"{facet_name} operation '{op}' is also an operation of "
                                f"facet {others}; {how}")
        missing = [op for op in facet.type.operations()
                   if not callable(getattr(cls, facet.method_name(op), None))]
        if missing:
            raise TypeError(f"{facet_name} lacks operations: {', '.join(missing)}")
