"""zccm: typed components on Eclipse Zenoh, in the spirit of the CORBA Component Model."""

from .component import Component, Context, periodic
from .errors import (
    CallError,
    CallTimeout,
    DeviceError,
    LifecycleError,
    NotConnected,
    PlanError,
    ProviderUnavailable,
    RemoteError,
    SetupError,
    Stopped,
    ZccmError,
)
from .interface import Interface
from .lifecycle import State
from .message import Message
from .ports import EventSink, EventSource, Facet, Receptacle

__all__ = [
    "CallError",
    "CallTimeout",
    "Component",
    "Context",
    "DeviceError",
    "EventSink",
    "EventSource",
    "Facet",
    "Interface",
    "LifecycleError",
    "Message",
    "NotConnected",
    "PlanError",
    "ProviderUnavailable",
    "Receptacle",
    "RemoteError",
    "SetupError",
    "State",
    "Stopped",
    "ZccmError",
    "periodic",
]
