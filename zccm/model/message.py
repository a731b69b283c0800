"""Messages: the framework's IDL structs, and how they travel on Zenoh.

Small structured messages travel as JSON. A message with one ``bytes`` field (a frame, a
blob) travels as those bytes, untouched, with its other fields as a JSON header in the
attachment: large payloads are never base64- or text-encoded on the way.

Every sample carries an attachment: wall time (ns), the sender's clock stamp (ns) and a
per-port sequence number, then the optional JSON header (``Envelope``). The message type's
wire name rides in the sample's encoding as its schema, so a receiver checks the type before
decoding. A wire name is declared (``__type_name__``) so that moving a class to another module
does not orphan recordings; names it had before are kept as ``__wire_aliases__``, and every
name a class was ever known by finds it again (``message_type``).
"""

from __future__ import annotations

import importlib
import json
import struct
import sys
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
_NOT_IMPORTABLE: dict[str, int] = {}  # module names that failed, against len(sys.path) then


class Message(BaseModel):
    """Base of every event and struct type exchanged between components."""

    model_config = ConfigDict(extra="forbid")

    __type_name__: ClassVar[str] = ""
    __wire_aliases__: ClassVar[tuple[str, ...]] = ()
    __blob_field__: ClassVar[str | None] = None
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
    """The class a wire name (or a former one) stands for, if this host can import it.

    Looks among the classes defined so far, then imports the installed interface modules
    (entry points of ``zccm.interfaces``), then tries ``module.Class`` as a last resort.
    """
    global _PLUGINS_LOADED
    if name not in _BY_WIRE_NAME and not _PLUGINS_LOADED:
        _PLUGINS_LOADED = True
        for entry in entry_points(group=INTERFACE_GROUP):
            try:
                entry.load()
            except Exception:  # a broken plug-in must not hide the others' types
                continue
    module, _, _ = name.rpartition(".")
    # a name read from a file may be hostile: never import the standard library by it
    # (``antigravity`` opens a browser), only modules that can define message types. A
    # module that did not import is not tried again until sys.path grows (a plan's folder).
    if name not in _BY_WIRE_NAME and module and module.split(".")[0] not in \
            sys.stdlib_module_names and _NOT_IMPORTABLE.get(module) != len(sys.path):
        try:
            importlib.import_module(module)
        except Exception:  # not a module here: an unknown type, not a failure
            _NOT_IMPORTABLE[module] = len(sys.path)
            return None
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


def describe_payload(encoding: str, payload: bytes, header: bytes) -> Any:
    """Decode a sample without its Python class: for echo, record and replay tools."""
    base, _ = split_encoding(encoding)
    if base == JSON_ENCODING:
        try:
            return json.loads(payload)
        except ValueError:
            return {"<invalid json>": payload[:64].decode("utf-8", "replace")}
    fields: dict[str, Any] = json.loads(header) if header else {}
    fields["<bytes>"] = len(payload)
    return fields
