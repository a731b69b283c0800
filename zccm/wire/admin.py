"""Finding live instances (from liveliness alone) and asking them about themselves:
what launchers and CLI tools start from."""

from __future__ import annotations

import time
from dataclasses import dataclass

import zenoh

from zccm.errors import AdminError
from zccm.wire import keys, protocol
from zccm.wire.protocol import InstanceInfo


@dataclass(frozen=True)
class LiveInstance:
    deployment: str
    node: str
    instance: str


def live_instances(session: zenoh.Session, *, deployment: str = "*",
                   timeout: float = 1.0) -> list[LiveInstance]:
    found = set()
    for reply in session.liveliness().get(keys.alive_pattern(deployment), timeout=timeout):
        if reply.ok is not None:
            found.add(LiveInstance(*keys.parse_alive(str(reply.ok.key_expr))))
    return sorted(found, key=lambda i: (i.deployment, i.node, i.instance))


def find_instance(session: zenoh.Session, name: str, *, patience: float = 2.0) -> LiveInstance:
    """Resolve ``INSTANCE`` or ``DEPLOYMENT/INSTANCE`` against what is alive."""
    deployment, _, instance = name.rpartition("/")
    deadline = time.monotonic() + patience
    while True:
        matches = [i for i in live_instances(session, deployment=deployment or "*")
                   if i.instance == instance]
        if matches or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    if not matches:
        raise AdminError(f"no live instance '{name}' (see `zccm list`)")
    if len(matches) > 1:
        options = ", ".join(f"{m.deployment}/{m.instance}" for m in matches)
        raise AdminError(f"'{name}' is ambiguous: {options}; name it DEPLOYMENT/INSTANCE")
    return matches[0]


def info(session: zenoh.Session, live: LiveInstance, *, timeout: float = 5.0) -> InstanceInfo:
    return protocol.ask(session, keys.admin(live.deployment, live.instance, "info"),
                        InstanceInfo, timeout=timeout)
