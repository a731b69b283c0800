"""The control plane on one local session: a request answered, refused, or naming a pattern
where it must name one key; and the framework's message types all known."""

from __future__ import annotations

import threading

import pytest
import zenoh

from zccm.errors import AdminError
from zccm.wire import keys, protocol
from zccm.wire.batch import pack_batch, unbatched, unpack_batch
from zccm.wire.protocol import CONTROL, Ack, ClockCommand, StateReply


def test_ask_gets_the_answer_or_the_refusal(session: zenoh.Session) -> None:
    heard: list[str] = []

    def serve(query: zenoh.Query) -> None:
        if not protocol.names_one_key(query):
            return
        command = protocol.request_of(query, ClockCommand)
        heard.append(command.action)
        if command.action == "stop":
            protocol.refuse(query, "ClockStopped", "nothing to stop")
        else:
            protocol.answer(query, Ack())

    queryable = session.declare_queryable(keys.clock_control("demo"), serve)
    try:
        reply = protocol.ask(session, keys.clock_control("demo"), Ack,
                             request=ClockCommand(action="start"), timeout=5.0)
        assert isinstance(reply, Ack)
        with pytest.raises(AdminError, match="ClockStopped: nothing to stop"):
            protocol.ask(session, keys.clock_control("demo"), Ack,
                         request=ClockCommand(action="stop"), timeout=5.0)
        with pytest.raises(AdminError, match="one key"):  # a pattern is refused, not served
            protocol.ask(session, keys.clock_control("*"), Ack,
                         request=ClockCommand(action="start"), timeout=5.0)
        assert heard == ["start", "stop"]
    finally:
        queryable.undeclare()


def test_a_reply_of_another_type_is_named(session: zenoh.Session) -> None:
    done = threading.Event()

    def serve(query: zenoh.Query) -> None:
        protocol.answer(query, Ack())
        done.set()

    queryable = session.declare_queryable(keys.admin("demo", "x", "state"), serve)
    try:
        with pytest.raises(AdminError, match=r"not a zccm\.StateReply"):
            protocol.ask(session, keys.admin("demo", "x", "state"), StateReply, timeout=5.0)
    finally:
        queryable.undeclare()
    assert done.is_set()


def test_no_answer_is_an_error_not_a_hang(session: zenoh.Session) -> None:
    with pytest.raises(AdminError, match="no answer on zccm/nobody/@clock/control"):
        protocol.ask(session, keys.clock_control("nobody"), Ack, timeout=0.3)


def test_every_control_key_is_declared_once_and_known() -> None:
    patterns = [control.pattern for control in CONTROL]
    assert len(patterns) == len(set(patterns))
    known = set(protocol.known_message_types())
    for control in CONTROL:
        for cls in (control.request, control.reply):
            assert cls is None or cls.type_name() in known
    assert {"zccm.ClockTick", "zccm.AdminEvent", "thesis.Pose2D", "vision.Image"} <= known


def test_a_batch_splits_back_into_its_messages() -> None:
    records = [(b"head-%d" % n, b"body-%d" % n) for n in range(5)]
    assert unpack_batch(pack_batch(records)) == records
    inner = "application/json;demo.Count"
    assert unbatched(f"zccm/batch;{inner}", pack_batch(records), None) == [
        (inner, body, head) for head, body in records]
    assert unbatched(inner, b"{}", b"h") == [(inner, b"{}", b"h")]  # not a batch: itself
