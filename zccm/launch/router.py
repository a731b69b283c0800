"""`zccm router`: a Zenoh router for a larger domain, with the domain's TLS and access rules.

A domain file that lists ``router`` endpoints puts the router there; nodes and tools then
connect to it (``mode: client`` sends everything through it, ``mode: peer`` also links the
peers to each other). With two or more, each router listens on its own (``--listen``) and
connects to the others, and a client that loses its router goes to another. The router's
own identity, for the certificates and the access rules, is ``router``. The Python binding
opens the session in router mode, so no zenohd is needed.
"""

from __future__ import annotations

import signal
import sys
import threading

import zenoh

from zccm.deploy.domain import ROUTER, Domain, config_of
from zccm.errors import UsageError, ZccmError, zenoh_reason


def serve(domain: Domain, listen: list[str]) -> int:
    endpoints = listen or list(domain.router)
    if not endpoints:
        raise UsageError("zccm router: the domain file lists no 'router' endpoint; "
                         "give one there or with --listen ENDPOINT")
    unsecured = [ep for ep in listen if domain.unsecured(ep)]
    if unsecured and not domain.insecure:
        raise UsageError(f"zccm router --listen {', '.join(unsecured)}: reached from other hosts"
                         " without a certificate; give a domain over mutual TLS (`zccm certs`)"
                         " or one that says `insecure: true`")
    # the domain's other routers: meshed, so that clients of either reach each other
    others = [ep for ep in domain.router if ep not in endpoints]
    settings = domain.settings(ROUTER) | {"mode": "router", "listen/endpoints": endpoints,
                                          "connect/endpoints": others}
    try:
        session = zenoh.open(config_of(settings))
    except zenoh.ZError as exc:
        raise ZccmError(f"router: cannot listen on {', '.join(endpoints)}: "
                        f"{zenoh_reason(exc)}") from None
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    print(f"router ready on {', '.join(endpoints)} ({session.info.zid()})", file=sys.stderr,
          flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
    return 0
