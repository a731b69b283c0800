"""The `zccm` command: its verbs, each added by the module that handles it, and the one
place that turns a user's mistake into an `error:` line and an exit code."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence
from typing import Any

import zenoh

from zccm.cli import doctor, graph, launching, layout, live, plan, playback, recordings
from zccm.cli.arguments import Parser, Verbs
from zccm.cli.terminal import escaped_output
from zccm.errors import PlanError, UsageError, ZccmError, zenoh_reason

VERB_MODULES = (plan, launching, recordings, playback, graph, layout, live, doctor)


def parser() -> argparse.ArgumentParser:
    top = Parser(
        prog="zccm", description="validate, launch, node, and the introspection tools")
    top.add_argument("--version", action="version", version=doctor.version())
    verbs = Verbs(top)
    for module in VERB_MODULES:
        module.add_verbs(verbs)
    p = verbs.add("completion", completion, "print a shell completion script: "
                  "zccm completion bash > /etc/bash_completion.d/zccm", domain=False)
    p.add_argument("shell", choices=("bash", "zsh", "tcsh"))
    return top


def completion(args: argparse.Namespace) -> int:
    import shtab

    print(shtab.complete(parser(), shell=args.shell))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    with escaped_output():
        return _run(argv)


class Signalled(KeyboardInterrupt):
    """SIGINT or SIGTERM, raised in the main thread so a verb's cleanups run."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _stop(signum: int, _frame: object) -> None:
    raise Signalled(signum)


def _run(argv: Sequence[str] | None) -> int:
    args = parser().parse_args(argv)
    # explicitly: a background job of a script inherits SIGINT ignored, and Python keeps
    # that; verbs that stop in order of their own (launch, record, node) replace these
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)
    try:
        code: Any = args.run(args)
    except PlanError as exc:
        for problem in exc.problems:
            print(f"error: {problem}", file=sys.stderr)
        return 2
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ZccmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except zenoh.ZError as exc:
        print(f"error: zenoh: {zenoh_reason(exc)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader went away (`| head`): nothing to report
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a file or folder the system refused: named, never a traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Signalled) else signal.SIGINT
        print(f"zccm {args.verb}: stopped by {signal.Signals(signum).name}", file=sys.stderr)
        return 128 + signum
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
