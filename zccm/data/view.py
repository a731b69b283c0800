"""`zccm view`: the live domain in Foxglove, over the Foxglove WebSocket protocol.

foxglove-sdk serves the protocol (the one foxglove_bridge speaks, on its port 8765 by
default) on loopback, and the front (zccm/data/front.py) takes clients on the public port
under either of its names, ``foxglove.sdk.v1`` or the older ``foxglove.websocket.v1``.
Every data key of the deployment becomes a channel once its first sample arrives, with the
schema and message form a recording of it would have (images and poses as Foxglove's own
types, everything else shaped for Foxglove's JSON reader; zccm/data/recording.py), the
deployment clock and admin events included. Log times are wall time, as in a recording,
or with ``--time stamp`` each message's own stamp, the deployment clock (simulated time in
a plan with a clock source), so Foxglove's timeline runs on the plan's time.

Needs the ``view`` extra (``pip install -e '.[view]'``).
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
import time
from functools import partial
from typing import Any

import zenoh

from zccm.data.actions import ActionRefused, Actions
from zccm.data.front import Front
from zccm.data.recording import ChannelInfo, channel_form, foxglove_data, foxglove_extras
from zccm.deploy.domain import Domain, identity
from zccm.deploy.plan import Plan
from zccm.errors import DecodeError, SetupError, ZccmError, clipped
from zccm.model import foxglove
from zccm.model.message import Envelope
from zccm.security.access import permits
from zccm.wire import keys
from zccm.wire.batch import messages_of
from zccm.wire.protocol import ClockTick

try:
    import foxglove as sdk
    from foxglove.websocket import Capability, ServerListener
except ImportError as exc:
    raise SetupError(f"zccm view needs the view extra: pip install -e '.[view]' ({exc})") from None

log = logging.getLogger("zccm.view")


class ViewError(ZccmError):
    """The live view cannot be served as asked."""


GRAPH_EVERY = 2.0  # s between the plan graph's messages, for clients that join later
SERVICES_EVERY = 2.0  # s between looks for new facet operations to serve
OPERATION_SCHEMA = "zccm.Operation"  # a facet operation: JSON arguments, its JSON result
GRAPH_SCHEMA = {
    "type": "object", "title": "zccm.PlanGraph",
    "properties": {
        "deployment": {"type": "string"},
        "instances": {"type": "array", "items": {"type": "object", "properties": {
            "name": {"type": "string"}, "type": {"type": "string"},
            "node": {"type": "string"}}}},
        "events": {"type": "array", "items": {"type": "object", "properties": {
            "source": {"type": "string"},
            "sinks": {"type": "array", "items": {"type": "string"}}}}},
        "facets": {"type": "array", "items": {"type": "object", "properties": {
            "user": {"type": "string"}, "provider": {"type": "string"}}}}}}


def plan_graph(plan: Plan) -> dict[str, Any]:
    """The plan's component graph as the live view's ``@plan`` channel carries it."""
    return {"deployment": plan.name,
            "instances": [{"name": n, "type": i.type, "node": i.node}
                          for n, i in plan.instances.items()],
            "events": [{"source": str(source), "sinks": [str(s) for s in sinks]}
                       for source, sinks in plan.events.items()],
            "facets": [{"user": str(user), "provider": str(provider)}
                       for user, provider in plan.facets.items()]}


class TimeBase:
    """The log time of each message, on one clock for every channel: wall time, or with
    ``by_stamp`` the deployment clock, a message's own stamp where it has one, the tick's
    time on ``@clock``, and the latest of those for what has none (admin events, the plan's
    graph), so Foxglove's timeline never mixes the two."""

    def __init__(self, *, by_stamp: bool) -> None:
        self.by_stamp = by_stamp
        self.latest = 0

    def log_time(self, encoding: str, payload: bytes, envelope: Envelope | None) -> int:
        if not self.by_stamp:
            return time.time_ns()
        if envelope is not None:
            self.latest = max(self.latest, envelope.stamp_ns)
            return envelope.stamp_ns
        if encoding.endswith(f";{ClockTick.type_name()}"):
            with contextlib.suppress(DecodeError):
                self.latest = max(self.latest, round(ClockTick.decode(payload).t * 1e9))
        return self.latest

    def now(self) -> int:
        return self.latest if self.by_stamp else time.time_ns()


class LiveView:
    """A Foxglove WebSocket server fed by a subscription to the domain's data and admin
    events, each message in the shape a recording gives it."""

    def __init__(self, session: zenoh.Session, *, deployment: str = "*", host: str = "127.0.0.1",
                 port: int = 8765, time_of: str = "wall", plan: Plan | None = None,
                 domain: Domain | None = None) -> None:
        """``time_of``: the log time of each message, "wall" (its arrival) or "stamp" (its
        envelope's deployment-clock stamp); ``plan``: serve its graph on ``zccm/NAME/@plan``
        (a launch knows it; `zccm view` alone does not); ``domain``: whose access rules
        the clients' actions are checked against (zccm/data/actions.py)."""
        self.session, self.deployment = session, deployment
        self.clock = TimeBase(by_stamp=time_of == "stamp")
        self.actions = Actions(session, deployment, allowed=partial(_allowed, domain),
                               report=self._report)
        self.context = sdk.Context()
        try:
            self.front = Front(host, port, upstream=0)
        except (OSError, OverflowError) as exc:  # a host that does not resolve, a port in use
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise ViewError(f"cannot serve the live view on {clipped(host, 60)}:{port}:"
                            f" {reason}") from None
        try:
            self.server = sdk.start_server(
                name=f"zccm {deployment}", host="127.0.0.1", port=0, context=self.context,
                capabilities=[Capability.ClientPublish, Capability.Parameters,
                              Capability.Services],
                supported_encodings=["json"], server_listener=_Listener(self.actions))
        except RuntimeError as exc:
            self.front.close()
            raise ViewError(f"cannot start the live view's server: "
                            f"{str(exc).removeprefix('FoxgloveError: ')}") from None
        self.front.upstream = int(self.server.port)
        self.forms: dict[str, ChannelInfo] = {}
        self.channels: dict[str, Any] = {}
        self.undecodable = 0
        self.refused: set[str] = set()  # keys a sample could not be shown of, logged once
        self.lock = threading.Lock()
        self.subscribers = [session.declare_subscriber(pattern, self._on_sample)
                            for pattern in (keys.deployment_data(deployment),
                                            keys.clock(deployment),
                                            keys.admin_events(deployment))]
        self.stopped = threading.Event()
        self.graph: threading.Thread | None = None
        if plan is not None:
            self.graph = threading.Thread(target=self._serve_graph, args=(plan,), daemon=True,
                                          name="zccm-view-graph")
            self.graph.start()
        self.served: set[str] = set()
        self.services = threading.Thread(target=self._serve_operations, daemon=True,
                                         name="zccm-view-services")
        self.services.start()

    def _serve_operations(self) -> None:
        """Every facet operation of the live instances as a service, added as instances
        come up (asked again every ``SERVICES_EVERY``)."""
        while not self.stopped.is_set():
            try:
                found = self.actions.operations()
            except Exception as exc:  # a stranger's answer must not stop the view
                log.warning("view: cannot list the facets' operations: %s", exc)
                found = {}
            new = [sdk.Service(name, schema=sdk.ServiceSchema(OPERATION_SCHEMA),
                               handler=partial(self._call, key))
                   for name, key in sorted(found.items()) if name not in self.served]
            if new:
                self.server.add_services(new)
                self.served |= {service.name for service in new}
            self.stopped.wait(SERVICES_EVERY)

    def _call(self, key: str, request: Any) -> bytes:
        try:
            return self.actions.call(key, request.payload)
        except ActionRefused as refused:
            raise RuntimeError(str(refused)) from None  # the client's call fails with it

    def _serve_graph(self, plan: Plan) -> None:
        channel = sdk.Channel(keys.plan_graph(plan.name), message_encoding="json",
                              context=self.context,
                              schema=sdk.Schema(name="zccm.PlanGraph", encoding="jsonschema",
                                                data=_json(GRAPH_SCHEMA)))
        graph = _json(plan_graph(plan))
        while not self.stopped.is_set():
            channel.log(graph, log_time=self.clock.now())
            self.stopped.wait(GRAPH_EVERY)

    @property
    def port(self) -> int:
        return self.front.port

    def _report(self, text: str) -> None:
        log.warning("view: a client's action refused: %s", text)
        self.server.publish_status(text, sdk.websocket.StatusLevel.Warning)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """Each message of a batch (zccm/wire/batch.py) is logged as if it came alone."""
        try:
            messages = messages_of(sample)
        except DecodeError:
            self.undecodable += 1
            return
        key = str(sample.key_expr)
        for encoding, payload, head in messages:
            try:
                self._log(key, encoding, payload,
                          Envelope.unpack(head) if head is not None else None)
            except Exception as exc:  # a stranger's sample must not stop the view
                self.undecodable += 1
                if key not in self.refused:
                    self.refused.add(key)
                    log.warning("view: a sample on %s cannot be shown (%s: %s); further ones"
                                " are counted", clipped(key, 120), type(exc).__name__,
                                str(exc)[:120])

    def _log(self, key: str, encoding: str, payload: bytes, envelope: Envelope | None) -> None:
        with self.lock:
            form = self.forms.get(key)
            if form is None:
                form = self.forms[key] = channel_form(encoding, payload, envelope)
                self.channels[key] = sdk.Channel(
                    key, message_encoding="json", context=self.context,
                    schema=sdk.Schema(name=form.schema_name, encoding="jsonschema",
                                      data=_json(form.schema)))
            channel = self.channels[key]
        data = foxglove_data(form, payload, envelope)
        if data is None:
            self.undecodable += 1
            return
        now = self.clock.log_time(encoding, payload, envelope)
        channel.log(data, log_time=now)
        for derived, schema_name, shape in foxglove_extras(key, form, payload, envelope):
            self._extra(derived, schema_name).log(_json(shape), log_time=now)

    def _extra(self, key: str, schema_name: str) -> Any:
        with self.lock:
            if key not in self.channels:
                self.channels[key] = sdk.Channel(
                    key, message_encoding="json", context=self.context,
                    schema=sdk.Schema(name=schema_name, encoding="jsonschema",
                                      data=_json(foxglove.SCHEMAS[schema_name])))
            return self.channels[key]

    def close(self) -> None:
        self.stopped.set()
        if self.graph is not None:
            self.graph.join()
        self.services.join()
        for subscriber in self.subscribers:
            subscriber.undeclare()
        self.front.close()
        self.server.stop()
        self.actions.close()


class _Listener(ServerListener):
    """foxglove-sdk's callbacks, handed to the view's actions (the rest keep the SDK's
    defaults)."""

    def __init__(self, actions: Actions) -> None:
        self.actions = actions

    def on_client_advertise(self, client: Any, channel: Any) -> None:
        self.actions.advertised(client.id, channel.id, channel.topic)

    def on_client_unadvertise(self, client: Any, client_channel_id: int) -> None:
        self.actions.unadvertised(client.id, client_channel_id)

    def on_message_data(self, client: Any, client_channel_id: int, data: bytes) -> None:
        self.actions.publish(client.id, client_channel_id, data)

    def on_get_parameters(self, client: Any, param_names: list[str],
                          request_id: str | None = None) -> list[Any]:
        return [sdk.Parameter(name, value=_parameter_value(value))
                for name, value in self.actions.parameters(param_names)]

    def on_set_parameters(self, client: Any, parameters: list[Any],
                          request_id: str | None = None) -> list[Any]:
        done = self.actions.set_parameters([(p.name, p.get_value()) for p in parameters])
        return [sdk.Parameter(name, value=_parameter_value(value)) for name, value in done]


def _parameter_value(value: Any) -> Any:
    """An attribute as a parameter: numbers, text, flags and lists of them as they are;
    anything else (a nested setting) as its JSON."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list | tuple) and all(isinstance(v, bool | int | float | str)
                                                for v in value):
        return list(value)
    return json.dumps(value)


def _allowed(domain: Domain | None, message: str, key: str) -> str:
    """Why the domain's access rules deny ``message`` on ``key`` to this process's
    identity; empty where they do not (or there are none)."""
    rules = domain.access_control if domain is not None else None
    if rules is None or permits(rules, identity(None), message, key):
        return ""
    return (f"denied: the domain's access rules let '{identity(None)}' send no {message} on"
            f" {key} (serve the view with the operator's certificate)")


def _json(value: object) -> bytes:
    return json.dumps(value).encode()
