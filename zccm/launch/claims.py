"""Claims on nodes: of two launchers bringing up the same node of a deployment, the one that
started first goes on, and a node of a live deployment is not brought up again."""

from __future__ import annotations

import time
from typing import Any

import zenoh

from zccm.deploy.domain import settle
from zccm.deploy.plan import Plan
from zccm.errors import LaunchError
from zccm.wire import keys
from zccm.wire.admin import live_instances


def claim(session: zenoh.Session, plan: Plan, nodes: list[str]) -> tuple[str, list[Any]]:
    """Refuse to bring up a node of a deployment that is live, or that another launcher
    is bringing up: of two launchers, the one that started first goes on. Returns the
    claim's name and the liveliness tokens that hold it while the launch runs (node
    managers stop the containers of a launcher whose tokens are gone)."""
    mine = f"{time.time_ns():020d}_{session.info.zid()}"
    tokens = [session.liveliness().declare_token(keys.launch_claim(plan.name, node, mine))
              for node in nodes]
    if list(session.info.peers_zid()):  # alone, there is nobody to ask
        settle(session, timeout=1.0, quiet=0.1)
    running = [i for i in live_instances(session, deployment=plan.name, timeout=0.5)
               if i.node in nodes]
    earlier = []
    for reply in session.liveliness().get(keys.launch_claims(plan.name), timeout=0.5):
        if reply.ok is not None:
            node, other = keys.parse_launch_claim(str(reply.ok.key_expr))
            if node in nodes and other < mine:
                earlier.append(node)
    if running or earlier:
        for token in tokens:
            token.undeclare()
        what = (", ".join(sorted(f"{i.instance} on {i.node}" for i in running))
                or f"being launched on {', '.join(sorted(set(earlier)))}")
        raise LaunchError(f"deployment {plan.name} is already live ({what}); stop that "
                          "launch first, or rename this plan")
    return mine, tokens
