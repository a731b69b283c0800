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

    def encode_call(self, args: tuple[Any, ...], kwargs: dict[str, Any]) -> bytes:
        names = list(self.arguments.model_fields)
        if len(args) > len(names):
            raise TypeError(f"{self.name}() takes {len(names)} arguments, {len(args)} given")
        values = dict(zip(names, args, strict=False)) | kwargs
        return self.arguments.model_validate(values).model_dump_json().encode()

    def decode_call(self, payload: bytes) -> dict[str, Any]:
        model = self.arguments.model_validate_json(payload or b"{}")
        return {name: getattr(model, name) for name in self.arguments.model_fields}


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
