"""Port declarations on a component class, and what they become on a live instance.

A declaration (``EventSource(Pose)``) is a descriptor on the class. On an instance it
returns what the host made for it: an ``OutPort`` to push on, a receptacle proxy to call
through. This module knows nothing of Zenoh: the host hands the ports their transport as
plain callables (``Context.senders``, ``Context.invokers``), which is what lets a component
run detached in a unit test.

Handlers and operations are bound by name at class definition: a sink's handler is
``on_<port>`` or the method decorated with ``@port.handler``; a facet operation is the method
of the same name or the one decorated with ``@facet.operation("name")``.
"""

from __future__ import annotations

import builtins
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from pydantic import BaseModel

from zccm.errors import NotConnected
from zccm.model.interface import Interface, Operation
from zccm.model.message import Message

M = TypeVar("M", bound=Message)
F = TypeVar("F", bound=Callable[..., Any])
I = TypeVar("I", bound=Interface)  # noqa: E741


class Port:
    """Common part of the four port kinds: a name, and the type it carries."""

    kind = ""
    type: builtins.type[Message] | builtins.type[Interface]

    def __init__(self, type_: builtins.type[Message] | builtins.type[Interface]) -> None:
        self.type = type_
        self.name = ""

    def __set_name__(self, owner: builtins.type, name: str) -> None:
        self.name = name

    @property
    def type_name(self) -> str:
        return self.type.type_name()

    def __get__(self, obj: object | None, owner: builtins.type) -> Any:
        """Reached on an instance only before ``Component.__init__`` bound the port."""
        if obj is None:
            return self
        raise AttributeError(f"{type(obj).__name__}.{self.name}: the port is bound in"
                             " Component.__init__, which has not run yet")


class EventSource(Port, Generic[M]):
    """Publishes events of one message type.

    ``max_bytes`` bounds the payload of a blob type (a frame), as a number or the name of an
    attribute that gives it: it sizes the shared-memory pool before the first frame.
    """

    kind = "source"
    type: builtins.type[M]

    def __init__(self, type_: builtins.type[M], max_bytes: int | str | None = None) -> None:
        _require(type_, Message, "EventSource")
        super().__init__(type_)
        self.max_bytes = max_bytes

    def declared_bytes(self, attributes: BaseModel) -> int | None:
        if isinstance(self.max_bytes, str):
            return int(getattr(attributes, self.max_bytes))
        return self.max_bytes

    if TYPE_CHECKING:

        def __get__(self, obj: Any, owner: builtins.type) -> OutPort[M]: ...


class EventSink(Port, Generic[M]):
    """Receives events of one message type; the handler is ``on_<port>`` or decorated.

    Every event is delivered in order by default. With ``latest_only`` a handler that falls
    behind gets the newest event that waited and the older ones are counted as superseded
    (ROS's keep-last of depth 1): what a feedback loop wants from a fast sensor.
    """

    kind = "sink"
    type: builtins.type[M]

    def __init__(self, type_: builtins.type[M], latest_only: bool = False) -> None:
        _require(type_, Message, "EventSink")
        super().__init__(type_)
        self.handler_name = ""
        self.latest_only = latest_only

    def __set_name__(self, owner: builtins.type, name: str) -> None:
        super().__set_name__(owner, name)
        self.handler_name = self.handler_name or f"on_{name}"

    def handler(self, fn: Callable[[Any, M], None]) -> Callable[[Any, M], None]:
        """Use the decorated method as this sink's handler instead of ``on_<port>``."""
        self.handler_name = fn.__name__
        return fn


class Facet(Port, Generic[I]):
    """Provides an interface; the component implements its operations as methods."""

    kind = "facet"
    type: builtins.type[I]

    def __init__(self, interface: builtins.type[I]) -> None:
        _require(interface, Interface, "Facet")
        super().__init__(interface)
        self.bound: dict[str, str] = {}  # operation -> method name, when decorated

    def operation(self, name: str) -> Callable[[F], F]:
        """Implement operation ``name`` with the decorated method, whatever it is called:
        for an operation whose name the framework uses or another facet shares."""
        if name not in self.type.operations():
            known = ", ".join(self.type.operations()) or "none"
            raise TypeError(f"{self.type_name} has no operation '{name}' (has: {known})")

        def bind(fn: F) -> F:
            self.bound[name] = fn.__name__
            return fn

        return bind

    def method_name(self, operation: str) -> str:
        return self.bound.get(operation, operation)


class Receptacle(Port, Generic[I]):
    """Uses an interface provided by another instance's facet; calls block up to ``timeout``.

    An ``optional`` receptacle may be left unconnected without a warning: a plan that does
    without what it is for (an experiment that does not explore)."""

    kind = "receptacle"
    type: builtins.type[I]

    def __init__(self, interface: builtins.type[I], *, timeout: float = 2.0,
                 optional: bool = False) -> None:
        _require(interface, Interface, "Receptacle")
        super().__init__(interface)
        self.timeout = timeout
        self.optional = optional

    if TYPE_CHECKING:

        def __get__(self, obj: Any, owner: builtins.type) -> I: ...


def _require(type_: Any, base: type, what: str) -> None:
    if not (isinstance(type_, type) and issubclass(type_, base)):
        raise TypeError(f"{what}({type_!r}): expected a subclass of {base.__name__}")


class OutPort(Generic[M]):
    """A source port on a live instance: ``push`` checks the type and hands on the message.

    A sender that checks the type itself (the hosted publisher's) becomes ``push`` as it is:
    one call less on the hot path."""

    def __init__(self, port: EventSource[M], send: Callable[[M], None]) -> None:
        self.port = port
        self._send = send
        if getattr(send, "checks_type", False):
            self.push = send  # type: ignore[method-assign, assignment]

    def push(self, message: M) -> None:
        if type(message) is not self.port.type:
            raise wrong_type(self.port.name, self.port.type, message)
        self._send(message)


def wrong_type(port: str, carried: builtins.type[Message], message: object) -> TypeError:
    return TypeError(f"port '{port}' carries {carried.type_name()}, got {type(message).__name__}")


Invoke = Callable[[Operation, bytes, float], bytes]


class ReceptacleProxy:
    """Typed stand-in for the connected facet: one method per operation of the interface."""

    def __init__(self, port: Receptacle[Any], invoke: Invoke | None) -> None:
        self._port = port
        self._invoke = invoke
        for name, operation in port.type.operations().items():
            setattr(self, name, self._method(operation))

    @property
    def connected(self) -> bool:
        return self._invoke is not None

    def _method(self, operation: Operation) -> Callable[..., Any]:
        def call(*args: Any, timeout: float | None = None, **kwargs: Any) -> Any:
            if self._invoke is None:
                raise NotConnected(
                    f"receptacle '{self._port.name}' ({self._port.type_name}) is not connected"
                )
            request = operation.encode_call(args, kwargs)
            reply = self._invoke(operation, request, timeout or self._port.timeout)
            return operation.result.validate_json(reply)

        call.__name__ = operation.name
        return call
