"""The control plane: every message that launchers, node managers, containers and instances
exchange besides the components' own data, and the one list of the keys they travel on.

Each message is a ``Message`` with one encoder and one decoder (its own ``encode``/``decode``);
``ask`` sends a request and decodes the reply or the error, ``answer`` and ``refuse`` are what
a queryable sends back. ``CONTROL`` lists every control key with who serves it and what it
carries, so access rules can be derived from one place.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import zenoh
from pydantic import Field

from zccm.errors import AdminError, zenoh_reason
from zccm.model import foxglove, ros2
from zccm.model.message import DecodeError, Message, registered_message_types
from zccm.wire import keys

M = TypeVar("M", bound=Message)


# -- replies common to every request -----------------------------------------------------
class ErrorReply(Message):
    """A request that was refused or failed: the error's type name and message."""

    __type_name__ = "zccm.ErrorReply"
    type: str
    message: str = ""


class Ack(Message):
    """A request that needs no answer but that it was done."""

    __type_name__ = "zccm.Ack"
    done: bool = True


# -- node managers and containers --------------------------------------------------------
class Assignment(Message):
    """What a container is to host: its node's part of the checked plan (a
    zccm.deploy.wiring.NodePart), the domain, where to write."""

    __type_name__ = "zccm.Assignment"
    node: str
    part: dict[str, Any]
    search_path: str  # the plan's folder, where its module:Class types are found
    domain: dict[str, Any]
    out_dir: str
    launcher: str | None = None  # the liveliness key of the launcher's claim on this node


class ContainerPhase(Message):
    """A line a container writes on stdout as it comes up (zccm/launch/hosts.py reads them):
    what it is doing now, so whoever waits for it knows it makes progress, and where it
    stuck if it does not. ``instances`` once it is ready."""

    __type_name__ = "zccm.ContainerPhase"
    phase: str
    instances: list[str] = Field(default_factory=list)


class ContainerHandle(Message):
    """Names one container a node manager started; ``grace`` for a stop. ``launcher``: the
    claim the asker holds it by (a stop from a launcher whose run was adopted by another
    is refused), or for ``adopt`` the claim it is to be held by from now on."""

    __type_name__ = "zccm.ContainerHandle"
    handle: str
    grace: float = 5.0
    launcher: str | None = None


class RunningContainer(Message):
    """A container a node manager runs: for which deployment and launcher claim, since
    when (Unix time), and whether that launcher is seen now."""

    __type_name__ = "zccm.RunningContainer"
    handle: str
    deployment: str
    launcher: str | None = None
    started: float = 0.0
    launcher_seen: bool = True
    alive: bool = True


class EndedRun(Message):
    """A deployment's container that its node manager ended on its own, and why: what
    `zccm launch --adopt` and `zccm list` show once there is nothing left to adopt."""

    __type_name__ = "zccm.EndedRun"
    handle: str
    deployment: str
    at: float  # Unix time
    reason: str


class ReplayStatus(Message):
    """A running `zccm replay`'s answer to each control op: where it is, after the op."""

    __type_name__ = "zccm.ReplayStatus"
    player: str
    paused: bool
    file: str
    offset_s: float  # into the recording
    published: int


class NodeRuns(Message):
    """A node manager's answer to ``runs``: what it runs now, and what it ended lately."""

    __type_name__ = "zccm.NodeRuns"
    node: str
    running: list[RunningContainer] = Field(default_factory=list)
    ended: list[EndedRun] = Field(default_factory=list)


class ContainerStatus(Message):
    """What a node manager knows of a container: ``alive`` whether its process runs (a
    stopped or hung one too: its silence is the launcher's to judge), ``phase`` its last
    ContainerPhase, and ``idle`` the seconds since it last showed progress (a new phase, or
    CPU time used by its main thread)."""

    __type_name__ = "zccm.ContainerStatus"
    alive: bool
    exit_code: int | None = None
    phase: str = ""
    idle: float = 0.0
    launcher: str | None = None  # the claim it runs for now (another, once adopted)


# -- the admin facet of an instance ------------------------------------------------------
class StateReply(Message):
    """An instance's state, with what its last state event carried (the result of a
    finished one, the error of one in error): a launcher that missed the event (cut off
    for a while) still reports it."""

    __type_name__ = "zccm.StateReply"
    state: str
    restarts: int = 0
    text: str = ""
    result: Any = None


class CountersReply(Message):
    __type_name__ = "zccm.CountersReply"
    counters: dict[str, int]


class AttributeValues(Message):
    """Attribute values by name: the reply of ``get``, the request and reply of ``set``."""

    __type_name__ = "zccm.AttributeValues"
    values: dict[str, Any]


class PortInfo(Message):
    __type_name__ = "zccm.PortInfo"
    name: str
    kind: str
    type: str
    key: str
    links: list[str] = []  # sinks of a source, sources of a sink, provider of a receptacle
    operations: list[str] = []
    encoding: str = ""
    json_schema: dict[str, Any] = {}


class InstanceInfo(Message):
    __type_name__ = "zccm.InstanceInfo"
    deployment: str
    instance: str
    node: str
    type: str
    cls: str
    state: str
    restarts: int
    counters: dict[str, int]
    ports: list[PortInfo]
    attributes: dict[str, Any]
    last_error: str = ""
    last_drop: str = ""  # the key and reason of the last sample it dropped
    result: Any = None


class AdminEvent(Message):
    """State changes, progress and results that an instance announces."""

    __type_name__ = "zccm.AdminEvent"
    instance: str
    node: str
    kind: str
    state: str | None = None
    done: float | None = None
    total: float | None = None
    text: str = ""
    result: Any = None


class LogEvent(Message):
    """One record of a component's logger, published beside its admin events (kind ``log``)
    so that recordings and the live view hold the logs as Foxglove's Log."""

    __type_name__ = "zccm.LogEvent"
    __foxglove_schemas__ = ("foxglove.Log",)
    stamp: float  # the deployment clock
    level: str  # DEBUG, INFO, WARNING, ERROR, CRITICAL
    logger: str
    message: str
    file: str = ""
    line: int = 0

    def to_foxglove(self) -> tuple[str, dict[str, Any]]:
        return "foxglove.Log", {"timestamp": foxglove.timestamp(self.stamp),
                                "level": foxglove.LOG_LEVELS.get(self.level, 0),
                                "message": self.message, "name": self.logger,
                                "file": self.file, "line": self.line,
                                **foxglove.exact_stamp(self.stamp)}

    def to_ros2(self) -> tuple[str, dict[str, Any]]:
        """rcl_interfaces/msg/Log, as ROS 2 nodes write /rosout."""
        return "rcl_interfaces/msg/Log", {"stamp": ros2.stamp(self.stamp),
                                          "level": ros2.LOG_LEVELS.get(self.level, 20),
                                          "name": self.logger, "msg": self.message,
                                          "file": self.file, "function": "",
                                          "line": max(0, self.line)}

    @classmethod
    def from_foxglove(cls, shape: dict[str, Any]) -> LogEvent:
        levels = {number: name for name, number in foxglove.LOG_LEVELS.items()}
        return cls(stamp=foxglove.stamp_of(shape), level=levels.get(shape["level"], "NOTSET"),
                   logger=shape["name"], message=shape["message"], file=shape["file"],
                   line=shape["line"])


# -- the deployment clock ----------------------------------------------------------------
class ClockTick(Message):
    """The deployment clock: simulated seconds since the clock started, and the rate it is
    paced at (None: as fast as the instances go)."""

    __type_name__ = "zccm.ClockTick"
    t: float
    rate: float | None = None  # a default: a recording leaves a None out, replay needs it back
    wake: bool = False  # the exact lockstep's second word on t: wake the sleepers of t
    followers: list[str] | None = None  # exact: the containers the clock waits for

    def to_ros2(self) -> tuple[str, dict[str, Any]]:
        """/clock, which ROS 2 nodes with use_sim_time follow."""
        return "rosgraph_msgs/msg/Clock", {"clock": ros2.stamp(self.t)}


class ClockCommand(Message):
    """Start or stop the ticks; ``followers``: the containers (``node/pid``) the clock waits
    for, None to wait for those that answer when it starts."""

    __type_name__ = "zccm.ClockCommand"
    action: Literal["start", "stop"]
    followers: list[str] | None = None


class ClockReached(Message):
    """Where one container is on the deployment clock (zccm/runtime/lockstep.py): its time, whether
    all its work is done (else the sim time it went busy), the earliest instant it has
    something due, and the deliveries it has sent and taken so far. ``n`` orders a
    container's reports, 0 for one of an older release; ``waking``: it has threads that
    sleep until t, to be woken once the instant's events are all handled."""

    __type_name__ = "zccm.ClockReached"
    t: float
    idle: bool = True
    since: float = 0.0
    next: float | None = None
    sent: dict[str, int] = Field(default_factory=dict)  # deliveries sent, by the sink's node
    received: int = Field(0, ge=0)
    waking: bool = False  # threads sleep until t and are not woken yet
    n: int = Field(0, ge=0)


# -- the list of control keys ------------------------------------------------------------
@dataclass(frozen=True)
class ControlKey:
    """One key of the control plane: its pattern, who serves it, what it carries."""

    pattern: str
    served_by: Literal["instance", "container", "clock source", "node manager", "launcher",
                       "replay"]
    request: type[Message] | None
    reply: type[Message] | None  # None: a publication, not a query
    operator_only: bool  # changes the deployment; everything else only reads it


REPLAY_OPS = ("pause", "resume", "toggle", "step", "status")  # ros2 bag play's services
ADMIN_READS: dict[str, type[Message]] = {
    "info": InstanceInfo, "state": StateReply, "counters": CountersReply,
    "get": AttributeValues}
ADMIN_WRITES: dict[str, type[Message]] = {
    "set": AttributeValues, "configure": StateReply, "activate": StateReply,
    "passivate": StateReply, "remove": StateReply, "restart": StateReply}

CONTROL: list[ControlKey] = [
    *(ControlKey(keys.admin("*", "*", op), "instance", None, reply, False)
      for op, reply in ADMIN_READS.items()),
    *(ControlKey(keys.admin("*", "*", op), "container" if op == "restart" else "instance",
                 AttributeValues if op == "set" else None, reply, True)
      for op, reply in ADMIN_WRITES.items()),
    ControlKey(keys.admin_events("*"), "instance", None, None, False),
    ControlKey(keys.alive_pattern(), "instance", None, None, False),
    ControlKey(keys.container_control("*", "*", "shutdown"), "container", None, Ack, True),
    ControlKey(keys.container_alive("*"), "container", None, None, False),
    ControlKey(keys.clock("*"), "clock source", None, None, False),
    ControlKey(keys.clock_control("*"), "clock source", ClockCommand, Ack, True),
    ControlKey(keys.clock_reached("*", "**"), "container", None, ClockReached, False),
    ControlKey(keys.node_manager("*", "start"), "node manager", Assignment, ContainerHandle,
               True),
    ControlKey(keys.node_manager("*", "status"), "node manager", ContainerHandle,
               ContainerStatus, False),
    ControlKey(keys.node_manager("*", "stop"), "node manager", ContainerHandle, Ack, True),
    ControlKey(keys.node_manager("*", "runs"), "node manager", None, NodeRuns, False),
    ControlKey(keys.node_manager("*", "adopt"), "node manager", ContainerHandle, Ack, True),
    ControlKey(keys.node_alive("*"), "node manager", None, None, False),
    ControlKey(keys.launch_claims("*"), "launcher", None, None, True),
    *(ControlKey(keys.replay_control("*", op), "replay", None, ReplayStatus, op != "status")
      for op in REPLAY_OPS),
]


# -- sending and answering ---------------------------------------------------------------
def encoding_of(cls: type[Message]) -> zenoh.Encoding:
    return zenoh.Encoding(cls.wire_encoding())


def error_of(raw: bytes) -> ErrorReply | None:
    """The error a zccm server sent; None for anything else (Zenoh's own timeout text)."""
    try:
        return ErrorReply.decode(raw)
    except DecodeError:
        return None


def error_payload(reply: zenoh.Reply) -> bytes:
    """What a failed reply carries (a reply is either ok or err)."""
    error = reply.err
    return error.payload.to_bytes() if error is not None else b""


ALIVE_EVERY = 0.1  # s between two looks at whether a late answer is still worth waiting for


def ask(session: zenoh.Session, key: str, reply_type: type[M], *, request: Message | None = None,
        timeout: float = 10.0, alive: Callable[[], bool] | None = None) -> M:
    """One query, its reply decoded; AdminError names the key for a refusal or no answer.
    With ``alive``, the wait lasts while ``alive()`` holds (up to ``timeout``): a loaded
    server answers late, a gone one never."""
    payload = request.encode()[0] if request is not None else b""
    replies = session.get(key, payload=payload, timeout=timeout)
    asked_alive = time.monotonic()
    while True:
        try:
            reply = replies.try_recv() if alive is not None else replies.recv()
        except zenoh.ZError:  # the query is over: nobody answered
            raise AdminError(f"no answer on {key}") from None
        if reply is not None:
            return decoded(key, reply, reply_type)
        assert alive is not None
        if time.monotonic() - asked_alive >= ALIVE_EVERY:
            if not alive():
                raise AdminError(f"no answer on {key}: whoever serves it is gone")
            asked_alive = time.monotonic()
        time.sleep(0.005)


def decoded(key: str, reply: zenoh.Reply, reply_type: type[M]) -> M:
    if reply.ok is not None:
        try:
            return reply_type.decode(reply.ok.payload.to_bytes())
        except DecodeError as exc:
            raise AdminError(f"{key}: the reply is not a {reply_type.type_name()}: "
                             f"{exc}") from None
    raw = error_payload(reply)
    error = error_of(raw)
    if error is None:
        raise AdminError(f"{key}: {zenoh_reason(raw.decode('utf-8', 'replace'))}")
    raise AdminError(f"{error.type}: {error.message}")


def answer(query: zenoh.Query, message: Message, *, key: str | None = None) -> None:
    """Reply on the query's key, or on ``key`` where the query was a pattern."""
    query.reply(key or query.key_expr, message.encode()[0], encoding=encoding_of(type(message)))


def refuse(query: zenoh.Query, kind: str, text: str) -> None:
    query.reply_err(ErrorReply(type=kind, message=text).encode()[0],
                    encoding=encoding_of(ErrorReply))


def names_one_key(query: zenoh.Query) -> bool:
    """A request that changes something must name one key: a pattern could reach every
    instance, container or node. Refuses the query and returns False if it does not."""
    if keys.is_concrete(str(query.key_expr)):
        return True
    refuse(query, "NotOneKey", f"{query.key_expr}: this request changes something; name one"
                               " key, not a pattern")
    return False


def request_of(query: zenoh.Query, cls: type[M]) -> M:
    """The query's payload as ``cls``; DecodeError if it is not one."""
    return cls.decode(query.payload.to_bytes() if query.payload is not None else b"")


def known_message_types() -> list[str]:
    """The wire names of every message type: the framework's own (this module's) and those
    of the installed interface modules."""
    return registered_message_types()
