"""The client side of the admin facet and of liveliness: what launchers and CLI tools ask."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import Any

import zenoh

from . import keys
from .errors import ZccmError

JSON = zenoh.Encoding("application/json")


class AdminError(ZccmError):
    """An admin request that was refused, failed, or found nobody to answer it."""


def request(session: zenoh.Session, key: str, payload: Any = None, timeout: float = 10.0) -> Any:
    body = b"" if payload is None else json.dumps(payload).encode()
    for reply in session.get(key, payload=body, encoding=JSON, timeout=timeout):
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes() or b"null")
        raw = reply.err.payload.to_bytes()
        try:
            error = json.loads(raw)
            message = f"{error.get('type', 'Error')}: {error.get('message', '')}"
        except (ValueError, AttributeError):
            message = raw.decode("utf-8", "replace")
        raise AdminError(message)
    raise AdminError(f"no answer on {key}")


@dataclass(frozen=True)
class LiveInstance:
    deployment: str
    node: str
    instance: str


def live_instances(session: zenoh.Session, deployment: str = "*",
                   timeout: float = 1.0) -> list[LiveInstance]:
    found = set()
    for reply in session.liveliness().get(keys.alive_pattern(deployment), timeout=timeout):
        if reply.ok is not None:
            found.add(LiveInstance(*keys.parse_alive(str(reply.ok.key_expr))))
    return sorted(found, key=lambda i: (i.deployment, i.node, i.instance))


def find_instance(session: zenoh.Session, name: str, patience: float = 2.0) -> LiveInstance:
    """Resolve ``INSTANCE`` or ``DEPLOYMENT/INSTANCE`` against what is alive."""
    deployment, _, instance = name.rpartition("/")
    deadline = time.monotonic() + patience
    while True:
        matches = [i for i in live_instances(session, deployment or "*")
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


def info(session: zenoh.Session, live: LiveInstance, timeout: float = 5.0) -> dict[str, Any]:
    return request(session, keys.admin(live.deployment, live.instance, "info"), timeout=timeout)
