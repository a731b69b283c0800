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


# How long a tool waits for an answer that should come at once: the default lease. The
# reply sets of a joined session (zccm.deploy.domain.join) end as soon as everyone answered,
# so only a stuck process makes a tool wait this long.
ANSWER_WAIT = 10.0


def live_instances(session: zenoh.Session, *, deployment: str = "*",
                   timeout: float = ANSWER_WAIT) -> list[LiveInstance]:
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


def info(session: zenoh.Session, live: LiveInstance, *,
         timeout: float = ANSWER_WAIT) -> InstanceInfo:
    return protocol.ask(session, keys.admin(live.deployment, live.instance, "info"),
                        InstanceInfo, timeout=timeout)


def infos(session: zenoh.Session, lives: list[LiveInstance], *,
          timeout: float = ANSWER_WAIT) -> dict[LiveInstance, InstanceInfo | str]:
    """Ask every instance at once: what each answered, or why it did not."""
    asked = {live: keys.admin(live.deployment, live.instance, "info") for live in lives}
    replies_of = {live: session.get(key, timeout=timeout) for live, key in asked.items()}
    found: dict[LiveInstance, InstanceInfo | str] = {}
    for live, key in asked.items():
        replies = replies_of[live]
        try:
            found[live] = protocol.decoded(key, replies.recv(), InstanceInfo)
        except zenoh.ZError:
            found[live] = f"no answer within {timeout:g} s"
        except AdminError as exc:
            found[live] = str(exc)
    return found


def unanswered(found: dict[LiveInstance, InstanceInfo | str]) -> str:
    """The line a view ends with when some live instances did not answer; empty if all did."""
    silent = [f"{live.deployment}/{live.instance} ({why})" for live, why in found.items()
              if isinstance(why, str)]
    if not silent:
        return ""
    return (f"{len(silent)} live instance(s) did not answer, so this view leaves out what "
            f"they would say: {', '.join(silent)}")
