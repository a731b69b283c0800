"""What every verb's arguments share: checked numbers and paths, the plan arguments, the
table of verbs, and the session a live tool runs on."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import zenoh

from zccm.deploy.domain import identity, join, load_domain, open_session, unlinked
from zccm.errors import AdminError, UsageError, ZccmError, clipped
from zccm.files import check_output
from zccm.wire import keys

Handler = Callable[[argparse.Namespace], int]


# Every number an option takes has a range, so no sleep, timeout or rate can overflow a wait
# (Python's waits end at about 9e9 s) or stall for good: docs/cli.md lists them.
MAX_SECONDS = 1e7  # 116 days: a duration, timeout or period
MIN_SECONDS = 1e-6  # a period or timeout shorter than this would spin
MAX_COUNT = 10**9
MIN_RATE, MAX_RATE = 1e-3, 1e6  # Hz


def _number(text: str, at_least: float, at_most: float, *, strictly: bool,
            integer: bool) -> float:
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text[:40]}' is not a number") from None
    if not math.isfinite(value) or value < at_least or (strictly and value == at_least) \
            or value > at_most:
        low = f"more than {at_least:g}" if strictly else f"at least {at_least:g}"
        raise argparse.ArgumentTypeError(f"must be a finite number {low} and at most"
                                         f" {at_most:g}, got '{text[:40]}'")
    return value


def seconds(text: str) -> float:
    """A duration or an offset: finite and not negative."""
    return _number(text, 0.0, MAX_SECONDS, strictly=False, integer=False)


def positive(text: str) -> float:
    """A period, a timeout or a size: long enough not to spin."""
    return _number(text, MIN_SECONDS, MAX_SECONDS, strictly=False, integer=False)


def rate(text: str) -> float:
    """A rate in Hz."""
    return _number(text, MIN_RATE, MAX_RATE, strictly=False, integer=False)


def count(text: str) -> int:
    return int(_number(text, 1, MAX_COUNT, strictly=False, integer=True))


def port(text: str) -> int:
    """A TCP port; 0: any free one."""
    return int(_number(text, 0, 65535, strictly=False, integer=True))


def days(text: str) -> int:
    """A certificate's validity: its end must be a date X.509 can write (before 9999)."""
    return int(_number(text, 1, 36500, strictly=False, integer=True))


def deployment(text: str) -> str:
    """A deployment's name, or * for every one."""
    if text != "*" and not keys.is_valid_name(text):
        raise argparse.ArgumentTypeError(f"'{clipped(text, 40)}' is not a deployment name"
                                         f" ({keys.NAME_RULE}), nor *")
    return text


def node_name(text: str) -> str:
    """A node's or an instance's name."""
    if not keys.is_valid_name(text):
        raise argparse.ArgumentTypeError(f"'{clipped(text, 40)}' is not a name"
                                         f" ({keys.NAME_RULE})")
    return text


def listed(text: str) -> list[str]:
    """One value per flag, or several joined by commas: a list option that leaves the
    positionals after it alone (`--topics 'camera/*' run.mcap`)."""
    values = [v.strip() for v in text.split(",")]
    if not all(values):
        raise argparse.ArgumentTypeError(f"'{text}': an empty value")
    return values


def output_file(text: str, option: str, *, inputs: Iterable[str | Path | None] = ()) -> Path:
    """A file this command will write, by the rule of zccm/files.py: never one of the
    command's ``inputs``, never a device, a FIFO or a link's target that is not a file."""
    return check_output(text, option, inputs=[Path(i) for i in inputs if i])


def output_folder(text: str, option: str) -> Path:
    """A results folder: made if missing, refused if it is a file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {text}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{option} {text}: cannot create it: {exc.strerror}") from None
    return path


class Parser(argparse.ArgumentParser):
    """argparse, but ``--option=--`` is an error: argparse takes the ``--`` out of the value
    and, left with nothing, hands the option an empty list past its type and range check
    (``--count=--`` would be ``[]``). Verbs' parsers are of this class too."""

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        if action.nargs is None and action.option_strings and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected a value,"
                       " got '--'")
        return super()._get_values(action, arg_strings)


class Verbs:
    """The subcommands of `zccm`: each verb module adds its own, with their arguments."""

    def __init__(self, top: argparse.ArgumentParser) -> None:
        self._sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(self, name: str, run: Handler, help_: str, *,
            domain: bool = True) -> argparse.ArgumentParser:
        """A verb that ``run`` handles; ``domain``: it takes --domain FILE."""
        parser = self._sub.add_parser(name, help=help_, description=help_)
        parser.set_defaults(run=run, verb=name)
        if domain:
            parser.add_argument("--domain", metavar="FILE",
                                help="domain file (default: everything on this machine)")
        return parser


def plan_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", help="deployment plan (YAML)")
    parser.add_argument("--set", action="append", default=[], metavar="INSTANCE.ATTR=VALUE",
                        help="override an attribute (VALUE is YAML); repeatable")
    parser.add_argument("--var", action="append", default=[], metavar="NAME=VALUE",
                        help="set one of the plan's vars (VALUE is YAML), before its repeats"
                        " are expanded; repeatable")


def sending(message: str, key_of: Callable[[argparse.Namespace], str]
            ) -> Callable[[Handler], Handler]:
    """A tool that sends ``message`` on the key ``key_of`` its arguments name: refused before
    it connects where the domain's access rules deny that to its identity, since a denied
    message is dropped unanswered and the tool could only say nobody answered."""

    def wrap(handler: Handler) -> Handler:
        def run(args: argparse.Namespace) -> int:
            from zccm.security.access import permits

            rules = load_domain(args.domain).access_control
            who, key = identity(None), key_of(args)
            try:
                denied = rules is not None and not permits(rules, who, message, key)
            except zenoh.ZError:  # not a key: the tool itself says what is wrong with it
                denied = False
            if denied:
                raise AdminError(
                    f"denied: the access rules of {args.domain} let '{who}' send no {message}"
                    f" on {key} (`zccm {args.verb}` is the operator's: run it with the "
                    "operator's certificate, ZCCM_IDENTITY unset)")
            return handler(args)

        return run

    return wrap


def on_a_session(tool: Callable[[zenoh.Session, argparse.Namespace], int]) -> Handler:
    """A live tool's handler, run on a session of the domain that reaches someone."""

    def run(args: argparse.Namespace) -> int:
        domain = load_domain(args.domain)
        session = open_session(domain, hub=False)
        try:
            missing = join(session, domain)
            if missing:
                print(f"warning: {unlinked(missing, domain.stuck_after)}", file=sys.stderr)
            if not domain.embedded and not list(session.info.peers_zid()) \
                    and not list(session.info.routers_zid()):
                _, connect = domain.endpoints_for(None)
                raise ZccmError(f"cannot reach the domain of {args.domain}: nothing answered at"
                                f" {', '.join(connect) or 'no endpoint'} (are its hosts up, and"
                                " is this host allowed in?)")
            return tool(session, args)
        finally:
            session.close()

    return run
