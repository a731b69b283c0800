"""The tools a user runs beside a live domain: list, ports, echo, hz, pub, call, config,
topic, interface and view (their work is in zccm/cli/introspect.py and zccm/data/view.py)."""

from __future__ import annotations

import argparse
import sys
import time

import zenoh

from zccm.cli import introspect
from zccm.cli.arguments import (
    Verbs,
    count,
    deployment,
    on_a_session,
    port,
    positive,
    rate,
    seconds,
    sending,
)
from zccm.deploy.domain import load_domain
from zccm.errors import UsageError
from zccm.wire import keys


def add_verbs(verbs: Verbs) -> None:
    verbs.add("list", list_instances, "list live instances with node, type and state")
    p = verbs.add("ports", ports, "show an instance's ports and connections")
    p.add_argument("instance", help="INSTANCE or DEPLOYMENT/INSTANCE")
    echo_arguments(verbs.add("echo", echo, "print the messages on a key, one JSON line each"))
    hz_arguments(verbs.add("hz", hz, "print the rate of messages on a key"))
    p = verbs.add("pub", pub, "publish a JSON message on a key")
    live_key(p.add_argument("key", help="key or INSTANCE.PORT"))
    p.add_argument("json", help="the message as JSON")
    p.add_argument("--type", help="message type name (default: the port's)")
    p.add_argument("--count", type=count, default=1)
    p.add_argument("--rate", type=rate, default=10.0, help="Hz, when --count > 1")
    p = verbs.add("call", call, "call a facet operation: INSTANCE.FACET.OP JSON")
    p.add_argument("target", help="INSTANCE.FACET.OPERATION")
    p.add_argument("json", nargs="?", default="{}", help="arguments as a JSON object")
    p.add_argument("--timeout", type=positive, default=5.0)
    p = verbs.add("config", config, "get or set an instance's attributes")
    p.add_argument("action", choices=("get", "set"))
    p.add_argument("instance")
    p.add_argument("attr", nargs="?")
    p.add_argument("value", nargs="?", help="YAML value (for set)")
    p = verbs.add("topic", topic, "the live data keys, as ros2 topic: list, info KEY (type, who"
                  " publishes and reads it), echo KEY, hz KEY", domain=False)
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    listing = _domain(actions.add_parser("list", help="every live data key"))
    listing.add_argument("--json", action="store_true")
    listing.add_argument("--names", action="store_true",
                         help="only the keys, one per line (for scripts and completion)")
    about = _domain(actions.add_parser("info", help="a key's type, publishers and readers"))
    live_key(about.add_argument("key", help="key or INSTANCE.PORT"))
    about.add_argument("--json", action="store_true")
    echo_arguments(_domain(actions.add_parser("echo", help="as zccm echo")))
    hz_arguments(_domain(actions.add_parser("hz", help="as zccm hz")))
    p = verbs.add("interface", interface, "message types: list, or show TYPE (its JSON"
                  " Schema)", domain=False)
    p.add_argument("action", choices=("list", "show"))
    p.add_argument("type", nargs="?", help="for show: a type name, e.g. thesis.Pose2D, or one"
                   " of Foxglove's as Foxglove shows it, e.g. foxglove.PoseInFrame")
    p = verbs.add("view", view, "serve the live domain to Foxglove (WebSocket, port 8765)")
    p.add_argument("--deployment", type=deployment, default="*", metavar="NAME",
                   help="default: every one")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default: this"
                   " machine only)")
    p.add_argument("--port", type=port, default=8765, help="0: any free port")
    p.add_argument("--time", choices=("wall", "stamp"), default="wall",
                   help="the log time Foxglove gets: when the view received the message"
                   " (default) or its stamp (the deployment clock)")
    p.add_argument("--duration", type=seconds, metavar="S", help="stop after S seconds")


# what completes a key argument in a shell: the live data keys, as keys and INSTANCE.PORT
LIVE_KEYS = "zccm topic list --names 2>/dev/null"
AS_INSTANCE_PORT = r"sed -n 's#^zccm/[^/]*/\([^/]*\)/\(.*\)$#\1.\2#p'"
BASH_LIVE_KEYS = f"""
_zccm_live_keys() {{
  local found="$({LIVE_KEYS})"
  compgen -W "$found $(printf '%s\\n' "$found" | {AS_INSTANCE_PORT})" -- "$1"
}}"""


def live_key(action: argparse.Action) -> None:
    action.complete = {  # type: ignore[attr-defined]
        "bash": "_zccm_live_keys", "zsh": f"($({LIVE_KEYS}))", "tcsh": f"`{LIVE_KEYS}`",
        "preamble": {"bash": BASH_LIVE_KEYS}}


def _domain(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("--domain", metavar="FILE",
                        help="domain file (default: everything on this machine)")
    return parser


def echo_arguments(p: argparse.ArgumentParser) -> None:
    p.set_defaults(run=echo)
    live_key(p.add_argument("key", help="key expression or INSTANCE.PORT"))
    p.add_argument("--count", type=count, help="exit after N messages")
    p.add_argument("--timeout", type=positive, help="give up after S seconds without a message")
    p.add_argument("--field", metavar="A.B",
                   help="print only this field of each message's data (as ros2 topic echo"
                   " --field; an index as s.0 or s[0])")


def hz_arguments(p: argparse.ArgumentParser) -> None:
    p.set_defaults(run=hz)
    live_key(p.add_argument("key", help="key expression or INSTANCE.PORT"))
    p.add_argument("-w", "--window", type=count, default=10000, metavar="N",
                   help="the rate over the last N messages, as ros2 topic hz (default: 10000)")
    p.add_argument("--every", type=positive, default=1.0, metavar="S",
                   help="report every S seconds (default: 1)")
    p.add_argument("--duration", type=seconds, help="exit after S seconds")


@on_a_session
def list_instances(session: zenoh.Session, args: argparse.Namespace) -> int:
    return introspect.list_instances(session, sys.stdout)


@on_a_session
def ports(session: zenoh.Session, args: argparse.Namespace) -> int:
    return introspect.show_ports(session, args.instance, sys.stdout)


@on_a_session
def echo(session: zenoh.Session, args: argparse.Namespace) -> int:
    return introspect.echo(session, args.key, sys.stdout, count=args.count,
                           timeout=args.timeout, field=args.field)


@on_a_session
def hz(session: zenoh.Session, args: argparse.Namespace) -> int:
    return introspect.hz(session, args.key, sys.stdout, duration=args.duration,
                         every=args.every, window=args.window)


def _instance_pattern(name: str) -> tuple[str, str]:
    """``DEPLOYMENT/INSTANCE`` or ``INSTANCE`` as (deployment or ``*``, instance)."""
    deployment, _, instance = name.rpartition("/")
    return deployment or "*", instance


def _pub_key(args: argparse.Namespace) -> str:
    if keys.is_key_expression(args.key) or "." not in args.key:
        return str(args.key)
    instance, _, port = args.key.rpartition(".")
    return keys.data(*_instance_pattern(instance), port)


def _call_key(args: argparse.Namespace) -> str:
    instance, facet, op = [*args.target.split("."), "*", "*", "*"][:3]
    return keys.operation(*_instance_pattern(instance), facet, op)


def _config_key(args: argparse.Namespace) -> str:
    return keys.admin(*_instance_pattern(args.instance), args.action)


@sending("put", _pub_key)
@on_a_session
def pub(session: zenoh.Session, args: argparse.Namespace) -> int:
    return introspect.pub(session, args.key, args.json, sys.stdout, type_name=args.type,
                          count=args.count, rate=args.rate)


@sending("query", _call_key)
@on_a_session
def call(session: zenoh.Session, args: argparse.Namespace) -> int:
    return introspect.call(session, args.target, args.json, sys.stdout, timeout=args.timeout)


@sending("query", _config_key)
@on_a_session
def config(session: zenoh.Session, args: argparse.Namespace) -> int:
    return introspect.config(session, args.action, args.instance, sys.stdout, attr=args.attr,
                             value=args.value)


@on_a_session
def topic(session: zenoh.Session, args: argparse.Namespace) -> int:
    if args.action == "list":
        return introspect.topic_list(session, sys.stdout, as_json=args.json, names=args.names)
    return introspect.topic_info(session, args.key, sys.stdout, as_json=args.json)


def interface(args: argparse.Namespace) -> int:
    if args.action == "list":
        return introspect.interface_list(sys.stdout)
    if not args.type:
        raise UsageError("zccm interface show needs a TYPE (`zccm interface list` names them)")
    return introspect.interface_show(args.type, sys.stdout)


@on_a_session
def view(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.data.view import LiveView

    live = LiveView(session, deployment=args.deployment, host=args.host, port=args.port,
                    time_of=args.time, domain=load_domain(args.domain))
    print(f"serving {args.deployment if args.deployment != '*' else 'every deployment'} over"
          f" the Foxglove WebSocket protocol at ws://{args.host}:{live.port} (Foxglove: Open"
          " connection, Foxglove WebSocket); Ctrl-C ends it", file=sys.stderr, flush=True)
    try:
        started = time.monotonic()
        while args.duration is None or time.monotonic() - started < args.duration:
            time.sleep(0.2)
    finally:
        live.close()
    return 0
