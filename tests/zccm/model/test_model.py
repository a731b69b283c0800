"""The component model without Zenoh: messages, interfaces, lifecycle, detached components."""

from __future__ import annotations

import pytest

from demo_components import Arithmetic, Caller, Count, Frame, Talker
from zccm import Component, EventSink, EventSource, Facet, Interface, Message
from zccm.errors import LifecycleError, NotConnected
from zccm.model.lifecycle import State, Transition, target_of
from zccm.model.message import DecodeError, Envelope, describe_payload


def test_json_message_round_trip() -> None:
    payload, header = Count(n=3, text="hi").encode()
    assert header == b"" and Count.decode(payload) == Count(n=3, text="hi")
    assert Count.wire_encoding() == "application/json;demo_components.Count"


def test_blob_message_travels_as_its_bytes() -> None:
    frame = Frame(width=2, height=1, data=b"\x00\x01\x02\x03\x04\x05")
    payload, header = frame.encode()
    assert payload is frame.data
    assert Frame.decode(payload, header) == frame
    assert Frame.wire_encoding().startswith("application/octet-stream;")
    described = describe_payload(Frame.wire_encoding(), payload, header)
    assert described == {"width": 2, "height": 1, "<bytes>": 6}


def test_decode_errors_name_the_field() -> None:
    with pytest.raises(DecodeError, match="n: Input should be a valid integer"):
        Count.decode(b'{"n": "three"}')
    with pytest.raises(DecodeError):
        Count.decode(b"not json")


def test_two_bytes_fields_are_refused() -> None:
    with pytest.raises(TypeError, match="at most one can travel as raw bytes"):
        class Twice(Message):
            a: bytes
            b: bytes


def test_envelope_packs_and_unpacks() -> None:
    envelope = Envelope(1, 2, 3, b'{"x":1}')
    assert Envelope.unpack(envelope.pack()) == envelope
    assert Envelope.unpack(None) == Envelope(0, 0, 0)


def test_interface_operations_are_typed() -> None:
    add = Arithmetic.operations()["add"]
    request = add.encode_call((1,), {"b": 2.5})
    assert add.decode_call(request) == {"a": 1.0, "b": 2.5}
    with pytest.raises(ValueError):
        add.encode_call(("x", 1), {})
    with pytest.raises(TypeError, match=r"add\(\) got multiple values for a"):
        add.encode_call((1,), {"a": 2, "b": 3})
    with pytest.raises(ValueError, match="Extra inputs are not permitted"):
        add.decode_call(b'{"a": 1, "b": 2, "c": 3}')
    with pytest.raises(TypeError, match="needs a type hint"):
        class Bad(Interface):
            def op(self, x) -> int: ...  # type: ignore[no-untyped-def]


def test_lifecycle_transitions() -> None:
    assert target_of(State.CREATED, Transition.CONFIGURE) is State.CONFIGURED
    assert target_of(State.PASSIVE, Transition.ACTIVATE) is State.ACTIVE
    assert target_of(State.ERROR, Transition.REMOVE) is State.REMOVED
    with pytest.raises(LifecycleError, match="cannot activate from state 'created'"):
        target_of(State.CREATED, Transition.ACTIVATE)
    with pytest.raises(LifecycleError, match=r"allowed from here: passivate\)"):
        target_of(State.ACTIVE, Transition.REMOVE)


def test_component_declarations_are_checked() -> None:
    with pytest.raises(TypeError, match="needs a handler method 'on_count'"):
        class Deaf(Component):
            count = EventSink(Count)
    with pytest.raises(TypeError, match="lacks operations: add, divide, slow"):
        class Lazy(Component):
            arithmetic = Facet(Arithmetic)
    with pytest.raises(TypeError, match="expected a subclass of Message"):
        EventSource(int)  # type: ignore[type-var]


def test_a_component_runs_detached() -> None:
    talker = Talker({"limit": 2})
    talker.configure()
    talker.tick()
    talker.tick()
    sent = talker.context.outputs["count"]  # the detached transport keeps what was pushed
    assert [m.n for m in sent] == [1, 2]
    assert talker.context.results == [{"sent": 2}]
    with pytest.raises(TypeError, match=r"carries demo_components\.Count"):
        talker.count.push(Frame(width=1, height=1, data=b""))  # type: ignore[arg-type]


def test_an_unconnected_receptacle_raises_not_connected() -> None:
    caller = Caller()
    assert not caller.arithmetic.connected
    with pytest.raises(NotConnected, match="receptacle 'arithmetic'"):
        caller.arithmetic.add(1, 2)


def test_a_port_used_before_the_component_is_initialised_says_so() -> None:
    class Early(Talker):
        def __init__(self) -> None:
            self.count.push(Count(n=0))  # before super().__init__ bound the port

    with pytest.raises(AttributeError, match=r"Early\.count: the port is bound in "
                                             r"Component\.__init__"):
        Early()
    assert isinstance(Talker.count, EventSource)  # on the class, the declaration


def test_a_payload_is_described_whatever_it_holds() -> None:
    """What echo and the tools print of a sample of a type they do not have: never raised."""
    from zccm.model.message import describe_payload, load_json

    blob = describe_payload("application/octet-stream;a.B", b"\x00" * 5, b"not json {")
    assert blob == {"<invalid json header>": "not json {", "<bytes>": 5}
    deep = describe_payload("application/json;a.B", b"[" * 100_000 + b"]" * 100_000, b"")
    assert deep["<reason>"] == "nested too deep"
    assert describe_payload("application/octet-stream", b"", b"[1]") == {"<header>": [1],
                                                                         "<bytes>": 0}
    with pytest.raises(ValueError, match="nested too deep"):
        load_json("[" * 100_000)


def test_every_field_that_may_be_none_has_a_default() -> None:
    """A recording leaves None values out of a message (Foxglove's schemas have no null),
    and replay takes them back from the type's defaults: a rate-max clock's ticks were all
    skipped on replay and export, their `rate` left out and required."""
    from zccm.model.message import message_type
    from zccm.wire.protocol import known_message_types

    missing = []
    for name in known_message_types():
        cls = message_type(name)
        assert cls is not None
        for field_name, info in cls.model_fields.items():
            if info.is_required() and "None" in str(info.annotation):
                missing.append(f"{name}.{field_name}")
    assert missing == []
