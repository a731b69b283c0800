"""zccm: typed components on Eclipse Zenoh, in the spirit of the CORBA Component Model."""

from zccm.errors import (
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
from zccm.model.component import Component, Context, periodic
from zccm.model.interface import Interface
from zccm.model.lifecycle import State
from zccm.model.message import Message
from zccm.model.ports import EventSink, EventSource, Facet, Receptacle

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
