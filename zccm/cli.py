"""The `zccm` command: validate, launch, node, and the introspection tools."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import zenoh

from .admin import AdminError
from .domain import load_domain, open_session, settle
from .errors import PlanError, ZccmError


def _session_tool(fn: Callable[[zenoh.Session, argparse.Namespace], int]) -> Callable[..., int]:
    def run(args: argparse.Namespace) -> int:
        session = open_session(load_domain(args.domain))
        try:
            settle(session)
            return fn(session, args)
        finally:
            session.close()

    return run


def cmd_validate(args: argparse.Namespace) -> int:
    from .plan import load_plan

    plan = load_plan(args.plan, args.set)
    if args.domain:
        domain = load_domain(args.domain)
        missing = sorted(set(plan.nodes) - set(domain.nodes))
        if missing:
            raise PlanError([f"{args.domain}: nodes: no entry for plan node(s)"
                             f" {', '.join(missing)}"])
    for warning in plan.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"{args.plan}: ok ({len(plan.instances)} instances on {len(plan.nodes)} node(s),"
          f" {sum(len(s) for s in plan.events.values())} event and {len(plan.facets)}"
          " facet connections)")
    return 0


def cmd_launch(args: argparse.Namespace) -> int:
    from .launch import Launcher, LaunchError
    from .plan import load_plan

    plan = load_plan(args.plan, args.set)
    domain = load_domain(args.domain)
    for warning in plan.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    try:
        launcher = Launcher(plan, domain, Path(args.out), [args.node] if args.node else None,
                            args.duration)
    except LaunchError as exc:
        raise ZccmError(str(exc)) from None
    return launcher.run()


def cmd_node(args: argparse.Namespace) -> int:
    from .nodemanager import serve

    return serve(args.name, load_domain(args.domain))


def cmd_container(args: argparse.Namespace) -> int:
    from .container import main

    return main()


def cmd_graph(args: argparse.Namespace) -> int:
    from .graph import render, to_dot
    from .plan import load_plan

    dot = to_dot(load_plan(args.plan, args.set))
    if args.output is None:
        sys.stdout.write(dot)
        return 0
    try:
        print(f"wrote {render(dot, Path(args.output))}")
    except (ValueError, FileNotFoundError) as exc:
        raise ZccmError(str(exc)) from None
    return 0


@_session_tool
def cmd_list(session: zenoh.Session, args: argparse.Namespace) -> int:
    from .introspect import list_instances

    return list_instances(session, sys.stdout)


@_session_tool
def cmd_ports(session: zenoh.Session, args: argparse.Namespace) -> int:
    from .introspect import show_ports

    return show_ports(session, args.instance, sys.stdout)


@_session_tool
def cmd_echo(session: zenoh.Session, args: argparse.Namespace) -> int:
    from .introspect import echo

    return echo(session, args.key, args.count, sys.stdout, args.timeout)


@_session_tool
def cmd_hz(session: zenoh.Session, args: argparse.Namespace) -> int:
    from .introspect import hz

    return hz(session, args.key, args.duration, sys.stdout, args.window)


@_session_tool
def cmd_pub(session: zenoh.Session, args: argparse.Namespace) -> int:
    from .introspect import pub

    return pub(session, args.key, args.json, args.type, args.count, args.rate, sys.stdout)


@_session_tool
def cmd_call(session: zenoh.Session, args: argparse.Namespace) -> int:
    from .introspect import call

    return call(session, args.target, args.json, args.timeout, sys.stdout)


@_session_tool
def cmd_config(session: zenoh.Session, args: argparse.Namespace) -> int:
    from .introspect import config

    return config(session, args.action, args.instance, args.attr, args.value, sys.stdout)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="zccm", description=__doc__)
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, fn: Callable[[argparse.Namespace], int], help_: str,
                domain: bool = True) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_)
        p.set_defaults(run=fn)
        if domain:
            p.add_argument("--domain", metavar="FILE",
                           help="domain file (default: everything on this machine)")
        return p

    def plan_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("plan", help="deployment plan (YAML)")
        p.add_argument("--set", action="append", default=[], metavar="INSTANCE.ATTR=VALUE",
                       help="override an attribute (VALUE is YAML); repeatable")

    p = command("validate", cmd_validate, "check a plan (and domain) without launching")
    plan_args(p)
    p = command("launch", cmd_launch, "launch a plan and supervise it until it ends")
    plan_args(p)
    p.add_argument("--node", help="launch only this logical node's part of the plan")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--out", default="out", metavar="DIR", help="results folder (default: out)")
    p = command("node", cmd_node, "run the node manager of a host")
    p.add_argument("name", help="logical node name")
    command("container", cmd_container, "host instances (started by launch or node)", False)
    p = command("graph", cmd_graph, "draw a plan's component graph (DOT, PNG, SVG)", False)
    plan_args(p)
    p.add_argument("-o", "--output", help="write to FILE (.dot, .png, .svg, .pdf)")
    command("list", cmd_list, "list live instances with node, type and state")
    p = command("ports", cmd_ports, "show an instance's ports and connections")
    p.add_argument("instance", help="INSTANCE or DEPLOYMENT/INSTANCE")
    p = command("echo", cmd_echo, "print the messages on a key, one JSON line each")
    p.add_argument("key", help="key expression or INSTANCE.PORT")
    p.add_argument("--count", type=int, help="exit after N messages")
    p.add_argument("--timeout", type=float, help="give up after S seconds without a message")
    p = command("hz", cmd_hz, "print the rate of messages on a key")
    p.add_argument("key", help="key expression or INSTANCE.PORT")
    p.add_argument("--window", type=float, default=1.0, help="report every S seconds")
    p.add_argument("--duration", type=float, help="exit after S seconds")
    p = command("pub", cmd_pub, "publish a JSON message on a key")
    p.add_argument("key", help="key or INSTANCE.PORT")
    p.add_argument("json", help="the message as JSON")
    p.add_argument("--type", help="message type name (default: the port's)")
    p.add_argument("--count", type=int, default=1)
    p.add_argument("--rate", type=float, default=10.0, help="Hz, when --count > 1")
    p = command("call", cmd_call, "call a facet operation: INSTANCE.FACET.OP JSON")
    p.add_argument("target", help="INSTANCE.FACET.OPERATION")
    p.add_argument("json", nargs="?", default="{}", help="arguments as a JSON object")
    p.add_argument("--timeout", type=float, default=5.0)
    p = command("config", cmd_config, "get or set an instance's attributes")
    p.add_argument("action", choices=("get", "set"))
    p.add_argument("instance")
    p.add_argument("attr", nargs="?")
    p.add_argument("value", nargs="?", help="YAML value (for set)")
    return top


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        code: Any = args.run(args)
    except PlanError as exc:
        for problem in exc.problems:
            print(f"error: {problem}", file=sys.stderr)
        return 2
    except (ZccmError, AdminError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except zenoh.ZError as exc:
        print(f"error: zenoh: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
