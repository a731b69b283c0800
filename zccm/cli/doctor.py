"""`zccm doctor`: what a user checks first when something does not start.

Each check prints one line, ``ok`` or ``FAIL`` with what to do; the exit code is 1 if any
check failed. Live checks (peers, instances, clocks) only report what they find: an empty
domain is not a failure.
"""

from __future__ import annotations

import sys
import threading
import time
from importlib.metadata import PackageNotFoundError, entry_points
from importlib.metadata import version as installed
from typing import TextIO

import zenoh

from zccm.cli.arguments import Verbs
from zccm.deploy.domain import join, load_domain, open_session, unlinked
from zccm.deploy.registry import GROUP as COMPONENT_GROUP
from zccm.errors import ZccmError, zenoh_reason
from zccm.wire import keys
from zccm.wire.admin import live_instances
from zccm.wire.protocol import ClockTick

CLOCK_PATIENCE = 1.5  # s of listening for clock ticks


def add_verbs(verbs: Verbs) -> None:
    verbs.add("doctor", lambda args: doctor(args.domain, sys.stdout, version()),
              "check the installation, the domain and its clocks")


def version() -> str:
    def of(name: str) -> str:
        try:
            return installed(name)
        except PackageNotFoundError:  # run from a source tree that was not installed
            return "unknown"

    return (f"zccm {of('zenoh-ccm')} (eclipse-zenoh {of('eclipse-zenoh')},"
            f" Python {sys.version.split()[0]})")


def doctor(domain_file: str | None, out: TextIO, version: str) -> int:
    failed = 0

    def report(ok: bool, what: str) -> None:
        nonlocal failed
        failed += not ok
        print(f"{'ok  ' if ok else 'FAIL'}  {what}", file=out, flush=True)

    report(True, version)
    for group in (COMPONENT_GROUP, "zccm.interfaces"):
        for entry in entry_points(group=group):
            try:
                entry.load()
                report(True, f"{group}: {entry.name} ({entry.value})")
            except Exception as exc:  # a plug-in that does not import: say which and why
                report(False, f"{group}: {entry.name} ({entry.value}) does not import:"
                              f" {type(exc).__name__}: {exc}")
    try:
        domain = load_domain(domain_file)
        session = open_session(domain, hub=False)
    except (ZccmError, zenoh.ZError, OSError) as exc:
        reason = zenoh_reason(exc) if isinstance(exc, zenoh.ZError) else str(exc)
        report(False, f"domain {domain_file or '(embedded)'}: {reason}")
        return 1
    try:
        missing = join(session, domain)
        if missing:
            report(False, unlinked(missing, domain.stuck_after))
        peers, routers = list(session.info.peers_zid()), list(session.info.routers_zid())
        where = domain_file or "embedded: everything on this machine, peer mode on loopback"
        reachable = domain.embedded or bool(peers or routers)
        report(reachable, f"domain {where}: {len(peers)} peers, {len(routers)} routers"
               + ("" if reachable else " - nothing answered: are its hosts up, and is this"
                  " host allowed in?"))
        live = live_instances(session)
        deployments = sorted({i.deployment for i in live})
        report(True, f"live: {len(live)} instances"
               + (f" in {', '.join(deployments)}" if deployments else ""))
        for name, tick in sorted(_clocks(session).items()):
            pace = "as fast as it goes" if tick.rate is None else f"rate {tick.rate:g}x"
            report(True, f"clock of {name}: t = {tick.t:.3f} s, {pace}")
    finally:
        session.close()
    return 1 if failed else 0


def _clocks(session: zenoh.Session) -> dict[str, ClockTick]:
    """The latest tick of every deployment clock heard within CLOCK_PATIENCE."""
    heard: dict[str, ClockTick] = {}
    lock = threading.Lock()

    def on_tick(sample: zenoh.Sample) -> None:
        try:
            tick = ClockTick.decode(sample.payload.to_bytes())
        except ZccmError:
            return
        with lock:
            heard[keys.deployment_of(str(sample.key_expr))] = tick

    subscriber = session.declare_subscriber(keys.clock("*"), on_tick)
    time.sleep(CLOCK_PATIENCE)
    subscriber.undeclare()
    with lock:
        return dict(heard)
