"""What a user has while a replay or an export runs: a progress line every few seconds, and
for a replay, pause and step from the keyboard when it runs on a terminal and from the domain
otherwise (`zccm replay-control`, as ros2 bag play's pause, resume and play_next services)."""

from __future__ import annotations

import argparse
import contextlib
import select
import sys
import termios
import threading
import tty
from collections.abc import Callable, Iterator
from pathlib import Path

import zenoh

from zccm.cli.arguments import Verbs, on_a_session, positive
from zccm.data.mcapfile import read_summary
from zccm.data.replay import PlayControl
from zccm.errors import AdminError
from zccm.wire import keys, protocol
from zccm.wire.protocol import REPLAY_OPS, ReplayStatus

EVERY = 5.0  # s between progress lines
KEYS = "space pauses and resumes, s steps one message"


def add_verbs(verbs: Verbs) -> None:
    p = verbs.add("replay-control", replay_control, "pause, resume, toggle or step a running "
                  "`zccm replay`, or show its status (as ros2 bag play's services)")
    p.add_argument("action", choices=REPLAY_OPS)
    p.add_argument("--player", metavar="NAME",
                   help="the replay to act on, as it named itself (default: the one running)")
    p.add_argument("--timeout", type=positive, default=2.0, metavar="S")


def recording_span(path: Path) -> float | None:
    """Seconds from a recording's first message to its last, from its summary; None for a
    file without one (an unfinished recording)."""
    summary = read_summary(path)
    statistics = summary.statistics if summary is not None else None
    if statistics is None or not statistics.message_count:
        return None
    return (statistics.message_end_time - statistics.message_start_time) / 1e9


@contextlib.contextmanager
def progress_lines(what: str, total: float | None,
                   now: Callable[[], tuple[float, int, str]]) -> Iterator[None]:
    """A line on stderr every EVERY s while the block runs: ``now()`` gives (seconds into
    the recording, messages so far, a note)."""
    done = threading.Event()

    def report() -> None:
        while not done.wait(EVERY):
            at, count, note = now()
            share = f" ({100 * at / total:.0f} %)" if total else ""
            of = f" of {total:.1f}" if total else ""
            print(f"{what}: {at:.1f}{of} s{share}, {count} messages{note}", file=sys.stderr,
                  flush=True)

    reporter = threading.Thread(target=report, daemon=True)
    reporter.start()
    try:
        yield
    finally:
        done.set()
        reporter.join()


@contextlib.contextmanager
def terminal_keys(control: PlayControl) -> Iterator[bool]:
    """Read single keys from the terminal while the block runs (yields whether it does): the
    terminal is put back as it was however the block ends."""
    stream = sys.stdin
    if not stream.isatty():
        yield False
        return
    fd = stream.fileno()
    saved = termios.tcgetattr(fd)
    done = threading.Event()

    def read() -> None:
        while not done.is_set():
            ready, _, _ = select.select([fd], [], [], 0.2)
            if not ready:
                continue
            key = stream.read(1)
            if key == " ":
                control.toggle()
                print("replay: paused" if control.paused else "replay: playing",
                      file=sys.stderr, flush=True)
            elif key in ("s", "n"):
                control.step()
            elif not key:  # the terminal closed
                return

    tty.setcbreak(fd)
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        yield True
    finally:
        done.set()
        reader.join(1.0)
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


@on_a_session
def replay_control(session: zenoh.Session, args: argparse.Namespace) -> int:
    player = args.player
    if player is None:
        running = _statuses(session, args.timeout)
        if not running:
            raise AdminError("no `zccm replay` is running on this domain")
        if args.action == "status":
            for status in running:
                print(status.encode()[0].decode())
            return 0
        if len(running) > 1:
            names = ", ".join(sorted(r.player for r in running))
            raise AdminError(f"{len(running)} replays are running ({names}): name one with"
                             " --player")
        player = running[0].player
    try:
        status = protocol.ask(session, keys.replay_control(player, args.action), ReplayStatus,
                              timeout=args.timeout)
    except AdminError:
        raise AdminError(f"no replay '{player}' answered within {args.timeout:g} s") from None
    print(status.encode()[0].decode())
    return 0


def _statuses(session: zenoh.Session, timeout: float) -> list[ReplayStatus]:
    """Every running replay's status, one reply each."""
    key = keys.replay_control("*", "status")
    return [protocol.decoded(key, reply, ReplayStatus)
            for reply in session.get(key, timeout=timeout)]
