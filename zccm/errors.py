"""Errors a component author or a user can meet, each saying what went wrong and where."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any


class ZccmError(Exception):
    """Base of every error the framework raises on purpose."""


class CallError(ZccmError):
    """A facet call through a receptacle did not return a result."""


class NotConnected(CallError):
    """The receptacle is not bound to any facet in the deployment plan."""


class ProviderUnavailable(CallError):
    """The receptacle is bound, but no live instance answers on that facet."""


class CallTimeout(CallError):
    """The provider did not answer within the receptacle's timeout."""


class RemoteError(CallError):
    """The provider's operation raised; its exception type and message travel back."""

    def __init__(self, key: str, remote_type: str, message: str) -> None:
        super().__init__(f"{key}: {remote_type}: {message}")
        self.key = key
        self.remote_type = remote_type
        self.remote_message = message


class DeviceError(ZccmError):
    """A component's world failed it, not its code: a device that is not there, a robot that
    does not answer. Its message says what and where; no traceback is shown for it."""


class SetupError(DeviceError):
    """What a component needs is not installed or not where the plan says (an optional
    extra, a file); said without a traceback, like a device that is not there."""


class LifecycleError(ZccmError):
    """A lifecycle transition that the state machine does not allow."""


class Stopped(ZccmError):
    """Raised inside sleep() and waits when the instance is being passivated or removed."""


class AdminError(ZccmError):
    """A control request (admin, node manager, clock) refused, failed, or unanswered."""


class DecodeError(ZccmError):
    """A payload that does not fit its declared message type."""


class UnknownType(ZccmError, LookupError):
    """A component or message type name that nothing installed or importable defines."""


class LaunchError(ZccmError):
    """A launch that cannot go on: a node that does not start, an instance that never
    comes up, a bring-up step refused."""


class PlanError(ZccmError):
    """A deployment plan or domain file that cannot be launched; carries every problem found."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems


def reason_of(err: Mapping[str, Any]) -> str:
    """One pydantic error in plain words: what a user reads after file:line: key."""
    if err["type"] == "extra_forbidden":
        return "unknown key"
    if err["type"] == "missing":
        if err.get("loc") and isinstance(err["loc"][-1], int):
            return f"too few items: item {err['loc'][-1]} is missing"
        return "required key is missing"
    return str(err["msg"]).removeprefix("Value error, ")


class UsageError(ZccmError):
    """A command-line argument that cannot be used as given (exit 2, like a bad plan)."""


def clipped(text: object, limit: int = 60) -> str:
    """A value as an error quotes it: a 500 KB name is not repeated whole."""
    shown = repr(text) if not isinstance(text, str) else text
    return shown if len(shown) <= limit else f"{shown[:limit - 20]}...{shown[-8:]}" \
        f" ({len(shown)} characters)"


RUST_SOURCE = re.compile(r"\s*\bat\s+\S+\.rs:\d+(:\d+)?\.?")


def zenoh_reason(text: object) -> str:
    """A Zenoh error without the paths of Zenoh's own build that it quotes."""
    return RUST_SOURCE.sub("", str(text)).strip()
