"""What a Foxglove client may do to a live run: publish on a sink (the Publish and Teleop
panels), read and set the instances' attributes (the Parameters panel) and call their facets'
operations (the Service Call panel), as `zccm pub`, `zccm config` and `zccm call` do from the
shell.

A client's message on a channel it advertised goes to the sink that the channel's topic
names: an instance's sink key (``zccm/DEPLOYMENT/INSTANCE/PORT``, as `zccm pub` takes it),
or ``/cmd_vel``, Teleop's default, for the one robot command sink of the deployment. It is
checked against the sink's type before it is put; a Twist (what Teleop sends, JSON of
geometry_msgs/Twist) to a thesis.VelocityCommand sink becomes a command held until the next
one (the robot's watchdog stops it when the panel goes quiet). Parameters are named
``INSTANCE.ATTRIBUTE`` (``DEPLOYMENT/INSTANCE.ATTRIBUTE`` when the view serves every
deployment); a set goes through the instance's admin ``set``, so its validation and its
configure-time rules apply. Where the domain has access rules, what they deny to the view's
identity is refused with the reason, never put to be dropped unanswered. A refusal is a
status message to the clients (Foxglove shows it in its Problems list).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from zccm.errors import AdminError, clipped
from zccm.model.message import Envelope, json_problem
from zccm.wire import keys, protocol
from zccm.wire.admin import infos, live_instances
from zccm.wire.protocol import AttributeValues, InstanceInfo

log = logging.getLogger("zccm.view")

TELEOP_TOPIC = "/cmd_vel"
COMMAND_TYPE = "thesis.VelocityCommand"
SENDER = "foxglove"
CALL_TIMEOUT = 10.0  # s a service call waits for its provider


class ActionRefused(Exception):
    """What a client asked that is not done, and why (a status message to it)."""


def twist_command(data: dict[str, Any]) -> dict[str, Any]:
    """A Twist as the robot's command: forward speed and turn rate, held until the next."""
    linear, angular = data.get("linear") or {}, data.get("angular") or {}
    return {"stamp": 0.0, "u1": float(linear.get("x", 0.0)), "u2": float(angular.get("z", 0.0)),
            "duration": 0.0, "seq": 0, "sender": SENDER}


def sinks_of(found: list[InstanceInfo]) -> dict[str, str]:
    """Every sink key of the live instances, with its message type."""
    return {port.key: port.type for info in found for port in info.ports
            if port.kind == "sink" and port.key}


def target(topic: str, sinks: dict[str, str], deployment: str) -> tuple[str, str]:
    """(key, type name) of the sink a client's topic names."""
    if topic == TELEOP_TOPIC:
        commands = sorted(k for k, t in sinks.items() if t == COMMAND_TYPE
                          and (deployment == "*" or k.startswith(f"{keys.ROOT}/{deployment}/")))
        if len(commands) != 1:
            raise ActionRefused(
                f"{TELEOP_TOPIC} drives the deployment's one robot command sink; there are "
                f"{len(commands)} ({', '.join(commands) or 'none live'}): set Teleop's topic "
                "to one of their keys")
        return commands[0], COMMAND_TYPE
    if topic not in sinks:
        near = sorted(sinks)[:8]
        raise ActionRefused(f"{clipped(topic, 120)} is no sink of a live instance: publish on"
                            f" one of {', '.join(near) or 'none'}"
                            f"{' ...' if len(sinks) > len(near) else ''}")
    return topic, sinks[topic]


def message_for(data: Any, type_name: str) -> bytes:
    """The JSON put on a sink of ``type_name``: checked against the type where it is
    known here, a Twist turned into a robot command."""
    if type_name == COMMAND_TYPE and isinstance(data, dict) and (
            "linear" in data or "angular" in data):
        data = twist_command(data)
    if problem := json_problem(type_name, data):
        raise ActionRefused(problem)
    return json.dumps(data).encode()


def parameter_name(info: InstanceInfo, attribute: str, deployment: str) -> str:
    qualified = "" if deployment != "*" else f"{info.deployment}/"
    return f"{qualified}{info.instance}.{attribute}"


def split_parameter(name: str) -> tuple[str, str, str]:
    """(deployment or "*", instance, attribute) of a parameter's name."""
    where, _, attribute = name.rpartition(".")
    deployment, _, instance = where.rpartition("/")
    if not instance or not attribute:
        raise ActionRefused(f"parameter {clipped(name, 80)}: names are INSTANCE.ATTRIBUTE")
    return deployment or "*", instance, attribute


class Actions:
    """The view's answers to what its clients ask, on the view's session."""

    def __init__(self, session: zenoh.Session, deployment: str,
                 allowed: Callable[[str, str], str], report: Callable[[str], None]) -> None:
        """``allowed(message, key)``: why the domain's rules deny it, empty if they do not;
        ``report``: says a refusal to the clients."""
        self.session, self.deployment = session, deployment
        self.allowed, self.report = allowed, report
        self.channels: dict[tuple[int, int], str] = {}  # (client, channel) -> topic
        self.publishers: dict[tuple[str, str], zenoh.Publisher] = {}
        self.sinks: dict[str, str] = {}
        self.sequence = 0
        self.lock = threading.Lock()

    def _live(self) -> list[InstanceInfo]:
        found = infos(self.session, live_instances(self.session, deployment=self.deployment))
        return [i for i in found.values() if isinstance(i, InstanceInfo)]

    # -- publishing ----------------------------------------------------------------------
    def advertised(self, client: int, channel: int, topic: str) -> None:
        with self.lock:
            self.channels[(client, channel)] = topic

    def unadvertised(self, client: int, channel: int) -> None:
        with self.lock:
            self.channels.pop((client, channel), None)

    def publish(self, client: int, channel: int, data: bytes) -> None:
        """One client message put on its sink, or a status saying why not."""
        try:
            topic = self.channels.get((client, channel))
            if topic is None:
                raise ActionRefused(f"a message on channel {channel}, which client {client} "
                                    "did not advertise")
            try:
                value = json.loads(data)
            except ValueError:
                raise ActionRefused(f"{clipped(topic, 80)}: the view takes JSON messages "
                                    "only") from None
            key, type_name = self._target(topic)
            if why := self.allowed("put", key):
                raise ActionRefused(why)
            payload = message_for(value, type_name)
            with self.lock:
                self.sequence += 1
                publisher = self.publishers.get((key, type_name))
                if publisher is None:
                    publisher = self.publishers[(key, type_name)] = \
                        self.session.declare_publisher(
                            key, encoding=zenoh.Encoding(f"application/json;{type_name}"))
                now = time.time_ns()
                publisher.put(payload, attachment=Envelope(now, now, self.sequence).pack())
        except ActionRefused as refused:
            self.report(str(refused))

    def _target(self, topic: str) -> tuple[str, str]:
        """The sink for ``topic``, looked up again among the live instances when it is not
        known yet (an instance that came up since)."""
        try:
            return target(topic, self.sinks, self.deployment)
        except ActionRefused:
            self.sinks = sinks_of(self._live())
            return target(topic, self.sinks, self.deployment)

    # -- parameters ----------------------------------------------------------------------
    def parameters(self, names: list[str]) -> list[tuple[str, Any]]:
        """(name, value) of every attribute of the live instances, or of those named."""
        found = [(parameter_name(info, attribute, self.deployment), value)
                 for info in self._live() for attribute, value in info.attributes.items()]
        wanted = set(names)
        return [(n, v) for n, v in found if not wanted or n in wanted]

    def set_parameters(self, values: list[tuple[str, Any]]) -> list[tuple[str, Any]]:
        """Set each through its instance's admin ``set``; (name, value) as they are after."""
        done: list[tuple[str, Any]] = []
        for name, value in values:
            try:
                deployment, instance, attribute = split_parameter(name)
                if deployment == "*":
                    deployment = self.deployment
                key = keys.admin(deployment, instance, "set")
                if why := self.allowed("query", key):
                    raise ActionRefused(why)
                updated = protocol.ask(self.session, key, AttributeValues,
                                       request=AttributeValues(values={attribute: value}))
                done.append((name, updated.values.get(attribute, value)))
            except (ActionRefused, AdminError) as refused:
                self.report(f"parameter {clipped(name, 80)}: {refused}")
        return done

    # -- services ------------------------------------------------------------------------
    def operations(self) -> dict[str, str]:
        """Every facet operation of the live instances: its service name
        (``[DEPLOYMENT/]INSTANCE.FACET.OPERATION``, as `zccm call` names it) and its key."""
        return {parameter_name(info, f"{port.name}.{op}", self.deployment):
                keys.operation(info.deployment, info.instance, port.name, op)
                for info in self._live() for port in info.ports if port.kind == "facet"
                for op in port.operations}

    def call(self, key: str, payload: bytes) -> bytes:
        """One operation called with the client's JSON arguments; its JSON result, or
        ActionRefused with the provider's error."""
        if why := self.allowed("query", key):
            raise ActionRefused(why)
        try:
            arguments = json.loads(payload or b"{}")
        except ValueError:
            raise ActionRefused("the arguments are not JSON") from None
        for reply in self.session.get(key, payload=json.dumps(arguments).encode(),
                                      timeout=CALL_TIMEOUT):
            if reply.ok is not None:
                return bytes(reply.ok.payload.to_bytes())
            error = protocol.error_of(protocol.error_payload(reply))
            raise ActionRefused(f"{error.type}: {error.message}" if error else
                                f"{key}: the call failed")
        raise ActionRefused(f"no answer on {key} within {CALL_TIMEOUT:g} s")

    def close(self) -> None:
        with self.lock:
            publishers = list(self.publishers.values())
            self.publishers.clear()
        for publisher in publishers:
            publisher.undeclare()
