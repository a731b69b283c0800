"""`zccm view` against a WebSocket client of the Foxglove protocol, on loopback."""

from __future__ import annotations

import asyncio
import json
import struct
from pathlib import Path

import pytest

from tests.conftest import PLANS, Processes, free_port, read_launch, wait_for

pytest.importorskip("foxglove", reason="the view extra is not installed: pip install -e "
                    "'.[view]'")
websockets = pytest.importorskip("websockets")

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


async def first_message(port: int, suffix: str,
                        offered: list[str] = SUBPROTOCOLS) -> tuple[str, dict, dict]:
    """(subprotocol, the channel advertised for the key ending in ``suffix``, its first
    message) as a Foxglove client sees them."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=offered) as ws:
        channel = None
        while channel is None:
            frame = await asyncio.wait_for(ws.recv(), 20)
            if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                channel = next((c for c in json.loads(frame)["channels"]
                                if c["topic"].endswith(suffix)), None)
        subscribe = json.dumps({"op": "subscribe",
                                "subscriptions": [{"id": 7, "channelId": channel["id"]}]})
        await ws.send(subscribe)
        while True:
            frame = await asyncio.wait_for(ws.recv(), 20)
            if isinstance(frame, str) and "Unknown channel ID" in frame:
                # foxglove-sdk 0.30 advertises a new channel to a client a moment before it
                # takes subscriptions to it: a subscription sent at once can be refused
                await asyncio.sleep(0.1)
                await ws.send(subscribe)
            if isinstance(frame, bytes) and frame[0] == 1:  # a message data frame
                subscription, _ = struct.unpack_from("<IQ", frame, 1)
                assert subscription == 7
                return ws.subprotocol, channel, json.loads(frame[13:])


def test_the_live_domain_is_served_to_a_foxglove_client(procs: Processes,
                                                         tmp_path: Path) -> None:
    procs.start("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path))
    wait_for(lambda: procs.active() == 3)
    port = free_port()
    view = procs.start("view", "--port", str(port), "--duration", "60")
    wait_for(lambda: view.poll() is None and _listening(port))
    protocol, channel, message = asyncio.run(first_message(port, "talker/count"))
    assert protocol == "foxglove.sdk.v1"  # the newer name, when both are offered
    # a client of the older name (Lichtblick, older Foxglove Studio) on the same port
    old, old_channel, old_message = asyncio.run(first_message(
        port, "talker/count", offered=["foxglove.websocket.v1"]))
    assert old == "foxglove.websocket.v1" and old_channel["topic"] == channel["topic"]
    assert json.loads(old_message["json"])["text"] == "hello"
    assert channel["topic"] == "zccm/services/talker/count" and channel["encoding"] == "json"
    assert channel["schemaEncoding"] == "jsonschema"
    assert json.loads(channel["schema"])["type"] == "object"
    sent = json.loads(message["json"])  # a type the viewer cannot import: its JSON as text
    assert sent["text"] == "hello" and sent["n"] > 0


def _listening(port: int) -> bool:
    import socket

    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) == 0


def test_a_launch_serves_its_own_run(procs: Processes, tmp_path: Path) -> None:
    port = free_port()
    launch = procs.start("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path),
                         "--view", "--view-port", str(port))
    wait_for(lambda: _listening(port))
    try:
        _, channel, message = asyncio.run(first_message(port, "talker/count"))
    except TimeoutError:
        launch.terminate()
        said = launch.communicate(timeout=20)[1]
        raise AssertionError(f"no message in 20 s; the launch said:\n{said[-3000:]}") from None
    assert channel["topic"] == "zccm/services/talker/count"
    assert channel["schemaName"] == "demo_components.Count"  # the launcher imports the type
    assert message["text"] == "hello"
    _, channel, graph = asyncio.run(first_message(port, "@plan"))  # the plan's graph
    assert channel["schemaName"] == "zccm.PlanGraph" and graph["deployment"] == "services"
    assert {"source": "talker.count", "sinks": ["listener.count"]} in graph["events"]
    assert {i["name"] for i in graph["instances"]} == {"talker", "listener", "calculator"}


def test_a_view_that_cannot_serve_says_why_and_leaves_nothing(procs: Processes,
                                                              tmp_path: Path) -> None:
    """A host that does not resolve, a port in use: one line, and `launch --view --record`
    neither launches nor leaves a recording begun."""
    result = procs.run("view", "--host", "999.1.1.1", "--duration", "1")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert "cannot serve the live view on 999.1.1.1:8765" in result.stderr
    port = free_port()
    first = procs.start("view", "--port", str(port))
    wait_for(lambda: _listening(port))
    taken = procs.run("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path), "--view",
                      "--view-port", str(port), "--record", str(tmp_path / "run.mcap"))
    assert taken.returncode == 1 and "Address already in use" in taken.stderr
    assert not list(tmp_path.glob("run.mcap*"))
    first.terminate()


async def act(port: int) -> dict[str, object]:
    """A client of the older subprotocol reading and setting an attribute and publishing
    on a sink, as Foxglove's Parameters and Publish panels do."""
    seen: dict[str, object] = {}
    async with websockets.connect(f"ws://127.0.0.1:{port}",
                                  subprotocols=["foxglove.websocket.v1"]) as ws:

        inbox: dict[str, list[dict]] = {}  # what came before it was waited for

        async def answer(op: str) -> dict:
            while not inbox.get(op):
                frame = await asyncio.wait_for(ws.recv(), 20)
                if isinstance(frame, str):
                    message = json.loads(frame)
                    inbox.setdefault(message["op"], []).append(message)
            return inbox[op].pop(0)

        seen["info"] = await answer("serverInfo")
        await ws.send(json.dumps({"op": "getParameters", "parameterNames": [], "id": "all"}))
        seen["parameters"] = await answer("parameterValues")
        await ws.send(json.dumps({"op": "setParameters", "id": "set", "parameters": [
            {"name": "talker.rate", "value": 80.0}]}))
        seen["set"] = await answer("parameterValues")
        await ws.send(json.dumps({"op": "advertise", "channels": [
            {"id": 1, "topic": "zccm/services/listener/count", "encoding": "json",
             "schemaName": "demo_components.Count"},
            {"id": 2, "topic": "zccm/services/nobody/here", "encoding": "json",
             "schemaName": "x"}]}))
        await asyncio.sleep(0.5)
        for _ in range(3):
            await ws.send(struct.pack("<BI", 1, 1) + json.dumps({"n": -5, "text": "fox"}).encode())
        await ws.send(struct.pack("<BI", 1, 2) + b"{}")
        seen["status"] = await answer("status")
        services = (await answer("advertiseServices"))["services"]
        add = next(s["id"] for s in services if s["name"] == "calculator.arithmetic.add")
        request = json.dumps({"a": 2, "b": 3}).encode()
        await ws.send(struct.pack("<BIII", 2, add, 9, 4) + b"json" + request)
        while True:
            frame = await asyncio.wait_for(ws.recv(), 20)
            if isinstance(frame, bytes) and frame[0] == 3:  # a service call's response
                service, call, length = struct.unpack_from("<III", frame, 1)
                assert (service, call) == (add, 9) and frame[13:13 + length] == b"json"
                seen["add"] = json.loads(frame[13 + length:])
                return seen


def test_a_foxglove_client_sets_attributes_publishes_and_calls_facets(procs: Processes,
                                                                   tmp_path: Path) -> None:
    port = free_port()
    launch = procs.start("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path),
                         "--view", "--view-port", str(port), "--duration", "12")
    wait_for(lambda: _listening(port) and procs.active() == 3)
    seen = asyncio.run(act(port))
    info = seen["info"]
    assert {"clientPublish", "parameters", "services"} <= set(info["capabilities"])
    assert seen["add"] == 5.0  # a facet operation, as Foxglove's Service Call panel calls it
    assert info["supportedEncodings"] == ["json"]
    values = {p["name"]: p["value"] for p in seen["parameters"]["parameters"]}
    assert values["talker.rate"] == 50.0 and "listener.expect" in values
    assert seen["set"]["parameters"] == [{"name": "talker.rate", "value": 80.0,
                                          "type": "float64"}]
    assert "zccm/services/nobody/here is no sink of a live instance" in seen["status"]["message"]
    launch.communicate(timeout=60)
    heard = json.loads((tmp_path / "listener.json").read_text())
    assert heard.count(-5) == 3  # what the client published, beside the talker's counts
    assert read_launch(tmp_path)["exit_code"] == 0


def test_with_stamps_every_channel_is_on_the_deployment_clock() -> None:
    """`--time stamp` once gave poses simulated time and @clock, @plan and admin events
    wall time: a timeline of 57 years."""
    from zccm.data.view import TimeBase
    from zccm.model.message import Envelope
    from zccm.wire.protocol import ClockTick

    clock = TimeBase(by_stamp=True)
    tick = ClockTick(t=12.5, rate=None)
    assert clock.log_time(tick.wire_encoding(), tick.encode()[0], None) == 12_500_000_000
    assert clock.log_time("application/json;thesis.Pose2D", b"{}",
                          Envelope(1_797_000_000_000_000_000, 12_510_000_000, 1)) == 12_510_000_000
    assert clock.log_time("application/json;zccm.AdminEvent", b"{}", None) == 12_510_000_000
    assert clock.now() == 12_510_000_000  # the plan's graph, beside them
    assert TimeBase(by_stamp=False).now() > 1_700_000_000_000_000_000  # wall time
