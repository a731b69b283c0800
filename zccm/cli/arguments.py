"""What every verb's arguments share: checked numbers and paths, the plan arguments, the
table of verbs, and the session a live tool runs on."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path

import zenoh

from zccm.deploy.domain import load_domain, open_session, settle
from zccm.errors import UsageError, ZccmError

Handler = Callable[[argparse.Namespace], int]


def _number(text: str, at_least: float, *, strictly: bool, integer: bool) -> float:
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(value) or value < at_least or (strictly and value == at_least):
        bound = f"more than {at_least:g}" if strictly else f"at least {at_least:g}"
        raise argparse.ArgumentTypeError(f"must be a finite number {bound}, got '{text}'")
    return value


def seconds(text: str) -> float:
    """A duration or an offset: finite and not negative."""
    return _number(text, 0.0, strictly=False, integer=False)


def positive(text: str) -> float:
    return _number(text, 0.0, strictly=True, integer=False)


def count(text: str) -> int:
    return int(_number(text, 1, strictly=False, integer=True))


def listed(text: str) -> list[str]:
    """One value per flag, or several joined by commas: a list option that leaves the
    positionals after it alone (`--topics 'camera/*' run.mcap`)."""
    values = [v.strip() for v in text.split(",")]
    if not all(values):
        raise argparse.ArgumentTypeError(f"'{text}': an empty value")
    return values


def output_file(text: str, option: str) -> Path:
    """A file this command will write: its folder must exist, and it must not be one."""
    path = Path(text)
    if path.is_dir():
        raise UsageError(f"{option} {text}: is a folder; give a file name")
    if not path.parent.is_dir():
        raise UsageError(f"{option} {text}: the folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK):
        raise UsageError(f"{option} {text}: the folder {path.parent} is not writable")
    return path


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


class Verbs:
    """The subcommands of `zccm`: each verb module adds its own, with their arguments."""

    def __init__(self, top: argparse.ArgumentParser) -> None:
        self._sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(self, name: str, run: Handler, help_: str, *,
            domain: bool = True) -> argparse.ArgumentParser:
        """A verb that ``run`` handles; ``domain``: it takes --domain FILE."""
        parser = self._sub.add_parser(name, help=help_, description=help_)
        parser.set_defaults(run=run)
        if domain:
            parser.add_argument("--domain", metavar="FILE",
                                help="domain file (default: everything on this machine)")
        return parser


def plan_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", help="deployment plan (YAML)")
    parser.add_argument("--set", action="append", default=[], metavar="INSTANCE.ATTR=VALUE",
                        help="override an attribute (VALUE is YAML); repeatable")


def on_a_session(tool: Callable[[zenoh.Session, argparse.Namespace], int]) -> Handler:
    """A live tool's handler, run on a session of the domain that reaches someone."""

    def run(args: argparse.Namespace) -> int:
        domain = load_domain(args.domain)
        session = open_session(domain)
        try:
            settle(session)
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
