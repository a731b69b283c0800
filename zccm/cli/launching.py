"""`zccm launch`, and the processes a launch is made of: `node`, `container`, `router`."""

from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path

from zccm.cli.arguments import (
    Verbs,
    node_name,
    output_file,
    output_folder,
    plan_arguments,
    port,
    seconds,
)
from zccm.deploy.domain import load_domain


def add_verbs(verbs: Verbs) -> None:
    p = verbs.add("launch", launch, "launch a plan and supervise it until it ends")
    plan_arguments(p)
    p.add_argument("--node", type=node_name,
                   help="launch only this logical node's part of the plan")
    p.add_argument("--duration", type=seconds, metavar="S", help="stop after S seconds")
    p.add_argument("--out", default="out", metavar="DIR", help="results folder (default: out)")
    p.add_argument("--record", metavar="FILE", help="record the run to an MCAP file")
    p.add_argument("--view", action="store_true",
                   help="serve the run live to Foxglove (WebSocket, --view-port)")
    p.add_argument("--view-port", type=port, default=8765, metavar="PORT",
                   help="the live view's port (default: 8765; 0: any free one)")
    p.add_argument("--adopt", action="store_true",
                   help="take over the live run of PLAN whose launcher is gone (its node "
                        "managers keep it for the domain's operator_grace) and end it as "
                        "this launch")
    p = verbs.add("node", node, "run the node manager of a host")
    p.add_argument("name", type=node_name, help="logical node name")
    verbs.add("container", container, "host instances (started by launch or node)",
              domain=False)
    p = verbs.add("router", router, "run a Zenoh router for the domain")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="listen here instead (repeatable); default: the domain's entry")


def launch(args: argparse.Namespace) -> int:
    from zccm.deploy.plan import load_plan
    from zccm.launch.launcher import Launcher

    plan = load_plan(args.plan, overrides=args.set, variables=args.var)
    domain = load_domain(args.domain)
    for warning in (*domain.warnings(), *plan.warnings):
        print(f"warning: {warning}", file=sys.stderr)
    record = None
    if args.record:
        from zccm.data.recording import Recorder, run_metadata

        inputs = (plan.source, *((Path(args.domain),) if args.domain else ()))
        record = partial(Recorder, path=output_file(args.record, "--record", inputs=inputs),
                         deployment=plan.name, metadata=run_metadata(plan, args.domain),
                         inputs=inputs)
    view = None
    if args.view:
        from zccm.data.view import LiveView

        view = partial(LiveView, deployment=plan.name, port=args.view_port, plan=plan,
                       domain=domain)
    launcher = Launcher(plan, domain, output_folder(args.out, "--out"),
                        nodes=[args.node] if args.node else None, duration=args.duration,
                        record=record, view=view, adopt=args.adopt)
    return launcher.run()


def node(args: argparse.Namespace) -> int:
    from zccm.launch.nodemanager import serve

    domain = load_domain(args.domain)
    for warning in domain.warnings():
        print(f"warning: {warning}", file=sys.stderr)
    return serve(args.name, domain)


def container(args: argparse.Namespace) -> int:
    from zccm.runtime.container import main

    return main()


def router(args: argparse.Namespace) -> int:
    from zccm.launch.router import serve

    domain = load_domain(args.domain)
    for warning in domain.warnings():
        print(f"warning: {warning}", file=sys.stderr)
    return serve(domain, args.listen)
