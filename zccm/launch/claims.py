"""Claims on nodes: one launcher at a time brings up a node of a deployment, and a node of
a live deployment is not brought up again.

On one machine the claim is a lock the kernel holds for the launcher (``flock`` on one file
per domain, deployment and node in the temporary directory): taken or refused at once,
whatever the load, and let go when the launcher ends, however it ends. The file says who
holds it, for the refusal. Across hosts the claim is a liveliness token per node, looked
for once the launcher's session has joined the domain (domain.join), with the reply set
complete rather than timed: of two launchers that bring up one node, the one that started
first goes on.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import re
import socket
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from zccm.deploy.domain import Domain, embedded_port
from zccm.deploy.plan import Plan
from zccm.errors import LaunchError
from zccm.wire import keys
from zccm.wire.admin import live_instances

LOCKS = Path(tempfile.gettempdir()) / "zccm-launches"
HOLDER_WAIT = 10.0  # s a held lock's holder may take to write who it is


@dataclass
class Holder:
    """Who holds a claim, as the refusal names it."""

    host: str
    pid: int | None
    started: float  # Unix time
    plan: str = ""

    def __str__(self) -> str:
        at = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(self.started))
        pid = f" (pid {self.pid})" if self.pid is not None else ""
        plan = f" from {self.plan}" if self.plan else ""
        return f"launched{plan} on {self.host}{pid} at {at}"


@dataclass
class MachineClaim:
    """The locks on this machine of the nodes one launcher brings up."""

    files: list[Any] = field(default_factory=list)

    def release(self) -> None:
        for handle in self.files:
            handle.close()
        self.files.clear()


def domain_key(domain: Domain) -> str:
    """A name for the domain: its port when embedded, its endpoints otherwise, and the
    network namespace they are in (the same addresses in another one are another
    network)."""
    try:
        network = f"-net{os.stat('/proc/self/ns/net').st_ino}"
    except OSError:
        network = ""
    if domain.embedded:
        return f"loopback-{embedded_port()}{network}"
    endpoints = sorted({*domain.router, *(ep for n in domain.nodes.values()
                                          for ep in (*n.listen, *n.connect))})
    return ("domain-" + hashlib.sha256(json.dumps(endpoints).encode()).hexdigest()[:16]
            + network)


def take_on_machine(domain: Domain, plan: Plan, nodes: list[str], *,
                    adopting: bool = False) -> MachineClaim:
    """Lock each node for this launcher, or refuse naming the launch that holds it. Where
    the lock folder cannot be used (another user's, read-only), the liveliness claim is
    all there is."""
    folder = LOCKS / domain_key(domain)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(OSError):  # shared by every user of the machine
            LOCKS.chmod(0o1777)
            folder.chmod(0o1777)
    except OSError:
        return MachineClaim()
    claim = MachineClaim()
    me = Holder(socket.gethostname(), os.getpid(), time.time(), str(plan.source))
    for node in nodes:
        path = folder / f"{plan.name}.{node}.lock"
        try:
            handle = open(path, "a+", encoding="utf-8")  # noqa: SIM115 (held for the launch)
        except OSError:
            continue
        if not _lock(handle):
            holder = _holder_of(handle)
            handle.close()
            claim.release()
            raise LaunchError(has_launcher(plan.name, node, holder) if adopting
                              else refusal(plan.name, node, holder))
        with contextlib.suppress(OSError):
            handle.seek(0)
            handle.truncate()
            handle.write(json.dumps(me.__dict__))
            handle.flush()
        claim.files.append(handle)
    return claim


def _lock(handle: Any) -> bool:
    """Take the lock, or see it held; its holder writes who it is a moment after taking
    it, so a held lock with nothing written yet is looked at again (for the stuck time at
    most: the holder could be descheduled) rather than refused without a name."""
    deadline = time.monotonic() + HOLDER_WAIT
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if _holder_of(handle) is not None or time.monotonic() > deadline:
                return False
            time.sleep(0.01)


def _holder_of(handle: Any) -> Holder | None:
    try:
        handle.seek(0)
        return Holder(**json.loads(handle.read()))
    except (OSError, ValueError, TypeError):
        return None


def refusal(deployment: str, node: str, holder: object) -> str:
    """``holder``: who has the node (a Holder, or what is running on it)."""
    return (f"deployment {deployment} is already live: node {node} is "
            f"{holder or 'held by another launch on this machine'}. To run a second copy "
            "beside it, give it a domain of its own (ZCCM_PORT=PORT zccm launch ..., or "
            "--domain FILE) or rename the plan (its name:); to replace it, stop that launch "
            "first")


def has_launcher(deployment: str, node: str, holder: object) -> str:
    return (f"deployment {deployment} has its launcher (node {node} is "
            f"{holder or 'held by another launch on this machine'}): --adopt takes over only"
            " a run whose launcher is gone")


def claim_id(session: zenoh.Session) -> str:
    """The liveliness name of a launcher's claim: when it started (so the first one goes
    on), its session and its host (for the refusal)."""
    host = re.sub(r"[^A-Za-z0-9.-]", "-", socket.gethostname())[:64] or "host"
    return f"{time.time_ns():020d}_{session.info.zid()}_{host}"


def holder_of_claim(claim: str) -> Holder:
    started, _, rest = claim.partition("_")
    _, _, host = rest.partition("_")
    return Holder(host or "another host", None,
                  int(started) / 1e9 if started.isdigit() else 0.0)


def claim(session: zenoh.Session, plan: Plan, nodes: list[str], *,
          patience: float = 10.0, adopting: bool = False) -> tuple[str, list[Any]]:
    """Refuse to bring up a node of a deployment that is live, or that another launcher
    is bringing up: of two launchers, the one that started first goes on. The session has
    joined the domain, so every reply set is complete; ``patience`` only bounds a reply
    that never ends. Returns the claim's name and the liveliness tokens that hold it
    while the launch runs (node managers stop the containers of a launcher whose tokens
    are gone). ``adopting`` a live run: refused while any other launcher claims it."""
    mine = claim_id(session)
    tokens = [session.liveliness().declare_token(keys.launch_claim(plan.name, node, mine))
              for node in nodes]
    running = [] if adopting else [
        i for i in live_instances(session, deployment=plan.name, timeout=patience)
        if i.node in nodes]
    earlier: dict[str, str] = {}
    for reply in session.liveliness().get(keys.launch_claims(plan.name), timeout=patience):
        if reply.ok is not None:
            node, other = keys.parse_launch_claim(str(reply.ok.key_expr))
            if node in nodes and other != mine and (adopting or other < mine):
                earlier.setdefault(node, other)
    if running or earlier:
        for token in tokens:
            token.undeclare()
        if earlier:
            node, other = sorted(earlier.items())[0]
            raise LaunchError((has_launcher if adopting else refusal)(
                plan.name, node, holder_of_claim(other)))
        what = ", ".join(sorted(f"{i.instance} on {i.node}" for i in running))
        raise LaunchError(refusal(plan.name, running[0].node, f"running {what}"))
    return mine, tokens
