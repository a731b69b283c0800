"""Messages: the framework's IDL structs, and how they travel on Zenoh.

Small structured messages travel as JSON. A message with one ``bytes`` field (a frame, a
blob) travels as those bytes, untouched, with its other fields as a JSON header in the
attachment: large payloads are never base64- or text-encoded on the way.

Every sample carries an attachment: wall time (ns), the sender's clock stamp (ns) and a
per-port sequence number, then the optional JSON header (``Envelope``). The message type's
wire name rides in the sample's encoding as its schema, so a receiver checks the type before
decoding. A wire name is declared (``__type_name__``) so that moving a class to another module
does not orphan recordings; names it had before are kept as ``__wire_aliases__``, and every
name a class was ever known by finds it again (``message_type``), among the registered
types only: a name from the wire or a file never makes this process import anything.
"""

from __future__ import annotations

import json
import re
import struct
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, ClassVar, Self

from pydantic import BaseModel, ConfigDict, ValidationError, create_model

from zccm.errors import DecodeError, reason_of

JSON_ENCODING = "application/json"
BLOB_ENCODING = "application/octet-stream"
# The envelope's layout: wall time ns, clock stamp ns, sequence. ``Envelope`` packs and
# unpacks it; the publisher's hot path (bindings.Publisher.send) uses this struct directly.
ENVELOPE = struct.Struct("<qqQ")
INTERFACE_GROUP = "zccm.interfaces"  # entry points: modules that define message types
_BY_WIRE_NAME: dict[str, type[Message]] = {}
_PLUGINS_LOADED = False  # the interface entry points are imported once per process


class Message(BaseModel):
    """Base of every event and struct type exchanged between components."""

    model_config = ConfigDict(extra="forbid")

    __type_name__: ClassVar[str] = ""
    __wire_aliases__: ClassVar[tuple[str, ...]] = ()
    __blob_field__: ClassVar[str | None] = None
    # the Foxglove schemas ``to_foxglove`` writes a message in (Foxglove shows those names)
    __foxglove_schemas__: ClassVar[tuple[str, ...]] = ()
    __header_fields__: ClassVar[set[str]] = set()
    __header_model__: ClassVar[type[BaseModel] | None] = None

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        if "__type_name__" not in cls.__dict__ or not cls.__dict__["__type_name__"]:
            cls.__type_name__ = f"{cls.__module__}.{cls.__qualname__}"
        for name in cls.wire_names():
            _BY_WIRE_NAME[name] = cls
        blobs = [name for name, f in cls.model_fields.items() if f.annotation is bytes]
        if len(blobs) > 1:
            raise TypeError(
                f"message {cls.__type_name__} has {len(blobs)} bytes fields ({', '.join(blobs)}); "
                "at most one can travel as raw bytes"
            )
        cls.__blob_field__ = blobs[0] if blobs else None
        cls.__header_fields__ = set(cls.model_fields) - set(blobs)
        if blobs and cls.__header_fields__:
            header: dict[str, Any] = {n: (f.annotation, f) for n, f in cls.model_fields.items()
                                      if n != blobs[0]}
            cls.__header_model__ = create_model(
                f"{cls.__name__}Header", __config__=ConfigDict(extra="forbid"), **header)

    @classmethod
    def type_name(cls) -> str:
        return cls.__type_name__

    @classmethod
    def wire_names(cls) -> tuple[str, ...]:
        """The wire name and every name this type was known by before."""
        return (cls.__type_name__, *cls.__dict__.get("__wire_aliases__", ()))

    @classmethod
    def wire_encoding(cls) -> str:
        base = BLOB_ENCODING if cls.__blob_field__ else JSON_ENCODING
        return f"{base};{cls.__type_name__}"

    def encode(self) -> tuple[bytes, bytes]:
        """Return (payload, header) as they go on the wire."""
        blob = self.__blob_field__
        if blob is None:
            return self.__pydantic_serializer__.to_json(self), b""
        others = self.__header_fields__
        header = self.__pydantic_serializer__.to_json(self, include=others) if others else b""
        return self.__dict__[blob], header

    @classmethod
    def decode(cls, payload: bytes, header: bytes = b"") -> Self:
        try:
            blob = cls.__blob_field__
            if blob is None:
                return cls.model_validate_json(payload)
            if cls.__header_model__ is None:
                return cls._assemble({blob: bytes(payload)})
            fields = cls.__header_model__.model_validate_json(header or b"{}").__dict__
            return cls._assemble({**fields, blob: bytes(payload)})
        except (ValidationError, ValueError) as exc:
            raise DecodeError(short_reason(exc)) from None

    @classmethod
    def _assemble(cls, values: dict[str, Any]) -> Self:
        """Build an instance whose values are already known valid (raw bytes from the wire).

        Equivalent to ``model_construct`` with every field given, at a tenth of its cost:
        for small blobs the construction was most of the receive path. The slots are set
        through their descriptors, which is half the cost of ``object.__setattr__``.
        """
        message = _NEW(cls)
        _SET_OBJECT(message, "__dict__", values)
        _SET_FIELDS(message, set(values))
        _SET_EXTRA(message, None)
        _SET_PRIVATE(message, None)
        return message


# BaseModel's slots, set directly by Message._assemble (a BaseModel has object's __new__)
_NEW = object.__new__
_SET_OBJECT = object.__setattr__
_SET_FIELDS = BaseModel.__dict__["__pydantic_fields_set__"].__set__
_SET_EXTRA = BaseModel.__dict__["__pydantic_extra__"].__set__
_SET_PRIVATE = BaseModel.__dict__["__pydantic_private__"].__set__


def number_fields(cls: type[Message], *, floats_only: bool = False) -> list[str]:
    """The fields of a message type that hold numbers, or lists and tuples of them (what a
    connection's offset and quantize act on); ``floats_only``: of floats, and never the stamp
    (what quantize rounds by default)."""
    found = []
    for name, info in cls.model_fields.items():
        text = str(info.annotation)
        if "str" in text or "bool" in text or "dict" in text:
            continue
        if floats_only:
            if "float" in text and name != "stamp":
                found.append(name)
        elif "float" in text or "int" in text:
            found.append(name)
    return found


def short_reason(exc: Exception) -> str:
    """A validation error on one line: at most three of its problems, with their fields."""
    if isinstance(exc, ValidationError):
        parts = []
        for err in exc.errors()[:3]:
            loc = ".".join(str(p) for p in err["loc"]) or "<root>"
            parts.append(f"{loc}: {reason_of(err)}")
        more = exc.error_count() - 3
        return "; ".join(parts) + (f" (+{more} more)" if more > 0 else "")
    return str(exc)


def json_problem(type_name: str, data: Any) -> str:
    """Why ``data`` cannot be sent as a ``type_name`` in JSON (empty: it can, or the type
    is not known here, and its receiver judges): what a tool checks before it publishes."""
    cls = message_type(type_name)
    if cls is None:
        return ""
    if cls.__blob_field__:
        return f"{type_name} carries raw bytes; it cannot be sent as JSON"
    try:
        cls.model_validate(data)
    except ValidationError as exc:
        return f"not a valid {type_name}: {short_reason(exc)}"
    return ""


@dataclass(frozen=True, slots=True)
class Envelope:
    """What travels beside a payload: when it was sent and in which order."""

    wall_ns: int
    stamp_ns: int
    seq: int
    header: bytes = b""

    def pack(self) -> bytes:
        return ENVELOPE.pack(self.wall_ns, self.stamp_ns, self.seq) + self.header

    @classmethod
    def unpack(cls, raw: bytes | None) -> Envelope:
        if not raw or len(raw) < ENVELOPE.size:
            return cls(0, 0, 0, b"")
        wall_ns, stamp_ns, seq = ENVELOPE.unpack_from(raw)
        return cls(wall_ns, stamp_ns, seq, raw[ENVELOPE.size :])


def message_type(name: str) -> type[Message] | None:
    """The class a wire name (or a former one) stands for, among the registered types.

    Registered are the classes defined so far in this process (the framework's, and those of
    the modules a plan's component types import) and those of the installed interface modules
    (entry points of ``zccm.interfaces``, imported once). A name read from the wire or a file
    is only ever looked up: importing the module it names would run code on a stranger's word.
    """
    global _PLUGINS_LOADED
    if name not in _BY_WIRE_NAME and not _PLUGINS_LOADED:
        _PLUGINS_LOADED = True
        for entry in entry_points(group=INTERFACE_GROUP):
            try:
                entry.load()
            except Exception:  # a broken plug-in must not hide the others' types
                continue
    return _BY_WIRE_NAME.get(name)


def registered_message_types() -> list[str]:
    """The wire names of the message types defined so far, after loading the interface
    modules (zccm.wire.protocol's ``known_message_types`` adds the framework's own)."""
    message_type("")
    return sorted(_BY_WIRE_NAME)


def split_encoding(encoding: str) -> tuple[str, str]:
    """Return (base encoding, type name) of a sample's encoding string."""
    base, _, schema = encoding.partition(";")
    return base, schema


def load_json(data: str | bytes) -> Any:
    """JSON from the wire or a file: whatever it holds, a ValueError if it is not JSON that
    this process can hold, never a RecursionError."""
    try:
        return json.loads(data)
    except RecursionError:
        raise ValueError("nested too deep") from None


_JSON_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"')


def json_depth(text: str) -> int:
    """How deep a JSON text nests, counted without parsing it (so without recursion)."""
    depth = deepest = 0
    for char in _JSON_STRINGS.sub("", text):
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def describe_payload(encoding: str, payload: bytes, header: bytes) -> Any:
    """Decode a sample without its Python class: for echo, record and replay tools. What does
    not decode is shown as what it is, never raised: anyone may put anything on a key."""
    base, _ = split_encoding(encoding)
    if base == JSON_ENCODING:
        try:
            return load_json(payload)
        except ValueError as exc:
            return {"<invalid json>": payload[:64].decode("utf-8", "replace"),
                    "<reason>": str(exc)[:80]}
    try:
        decoded = load_json(header) if header else {}
    except ValueError:
        decoded = {"<invalid json header>": header[:64].decode("utf-8", "replace")}
    fields = decoded if isinstance(decoded, dict) else {"<header>": decoded}
    fields["<bytes>"] = len(payload)
    return fields
