"""Interfaces: the operations a facet provides, declared as typed methods."""

from __future__ import annotations

import inspect
import typing
from dataclasses import dataclass
from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict, TypeAdapter, create_model


@dataclass(frozen=True)
class Operation:
    """One operation: its name, the model of its arguments and the adapter of its result."""

    name: str
    arguments: type[BaseModel]
    result: TypeAdapter[Any]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_names", tuple(self.arguments.model_fields))

    def encode_call(self, args: tuple[Any, ...], kwargs: dict[str, Any]) -> bytes:
        """The call's JSON. pydantic's validator and serializer are called directly: a call
        is on the round trip's path, and ``model_dump_json().encode()`` took 3 µs, not 0.7."""
        names: tuple[str, ...] = self._names  # type: ignore[attr-defined]
        if len(args) > len(names):
            raise TypeError(f"{self.name}() takes {len(names)} arguments, {len(args)} given")
        values = dict(zip(names, args, strict=False)) if args else kwargs
        if args and kwargs:
            twice = set(kwargs) & set(values)
            if twice:
                raise TypeError(f"{self.name}() got multiple values for "
                                f"{', '.join(sorted(twice))}")
            values.update(kwargs)
        arguments = self.arguments
        return arguments.__pydantic_serializer__.to_json(
            arguments.__pydantic_validator__.validate_python(values))

    def decode_call(self, payload: bytes) -> dict[str, Any]:
        """The arguments by name: the validated model's own fields (it forbids extras)."""
        return self.arguments.__pydantic_validator__.validate_json(payload or b"{}").__dict__


class Interface:
    """Base of facet interfaces: subclass it and declare methods with type hints."""

    __operations__: ClassVar[dict[str, Operation]] = {}
    __type_name__: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.__dict__.get("__type_name__"):
            cls.__type_name__ = f"{cls.__module__}.{cls.__qualname__}"
        operations = dict(getattr(cls, "__operations__", {}))
        for name, fn in cls.__dict__.items():
            if name.startswith("_") or not inspect.isfunction(fn):
                continue
            operations[name] = _operation_of(cls, name, fn)
        cls.__operations__ = operations

    @classmethod
    def operations(cls) -> dict[str, Operation]:
        return cls.__operations__

    @classmethod
    def type_name(cls) -> str:
        return cls.__type_name__


def _operation_of(owner: type, name: str, fn: Any) -> Operation:
    hints = typing.get_type_hints(fn, include_extras=True)
    fields: dict[str, Any] = {}
    for param in list(inspect.signature(fn).parameters.values())[1:]:
        if param.name not in hints:
            raise TypeError(
                f"{owner.__qualname__}.{name}: argument '{param.name}' needs a type hint")
        default = ... if param.default is inspect.Parameter.empty else param.default
        fields[param.name] = (hints[param.name], default)
    if "return" not in hints:
        raise TypeError(f"{owner.__qualname__}.{name}: the return type needs a hint")
    arguments = create_model(
        f"{owner.__qualname__}.{name}.arguments",
        __config__=ConfigDict(extra="forbid"),
        **fields,
    )
    return Operation(name, arguments, TypeAdapter(hints["return"]))
