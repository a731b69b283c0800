"""`zccm record`, `info`, `mcap` and `replay`: runs to MCAP files, and files back to runs."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import zenoh

from zccm.cli.arguments import (
    Verbs,
    deployment,
    listed,
    output_file,
    output_folder,
    positive,
    seconds,
)
from zccm.deploy.domain import join, load_domain, open_session, unlinked
from zccm.errors import UsageError, ZccmError
from zccm.files import regular_input

if TYPE_CHECKING:
    from zccm.data.replay import ReplayStats


def add_verbs(verbs: Verbs) -> None:
    p = verbs.add("record", record, "record a deployment's messages to MCAP")
    p.add_argument("-o", "--output", default="recording.mcap", metavar="FILE")
    p.add_argument("--deployment", type=deployment, default="*", metavar="NAME",
                   help="default: every one")
    p.add_argument("--topics", action="extend", type=listed, default=[], metavar="GLOB",
                   help="a key to record (whole key, or the part after zccm/DEPLOYMENT/);"
                   " repeatable, or A,B")
    p.add_argument("--exclude", action="extend", type=listed, default=[], metavar="GLOB",
                   help="repeatable, or A,B")
    p.add_argument("--compression", default="zstd", choices=("zstd", "lz4", "none"))
    split = p.add_mutually_exclusive_group()
    split.add_argument("--split-size", type=positive, metavar="MB")
    split.add_argument("--split-duration", type=positive, metavar="S")
    p.add_argument("--duration", type=seconds, metavar="S", help="stop after S seconds")
    p = verbs.add("info", info, "what an MCAP recording holds", domain=False)
    p.add_argument("file")
    p.add_argument("--plan", action="store_true", help="also print the stored plan and metadata")
    p.add_argument("--json", action="store_true", help="the summary as one JSON object")
    p = verbs.add("mcap", mcap, "MCAP file tools: cat FILE (its messages as JSON lines), "
                  "recover IN OUT, export --ros2 IN OUT, export --rosbag2 IN DIR", domain=False)
    p.add_argument("action", choices=("cat", "recover", "export"))
    p.add_argument("input")
    p.add_argument("output", nargs="?", help="recover, export: what to write")
    p.add_argument("--topics", action="extend", type=listed, default=[], metavar="GLOB",
                   help="cat: only these keys; repeatable, or A,B")
    p.add_argument("--exclude", action="extend", type=listed, default=[], metavar="GLOB",
                   help="cat: repeatable, or A,B")
    form = p.add_mutually_exclusive_group()
    form.add_argument("--ros2", action="store_true",
                      help="export: one .mcap in standard ROS 2 types (CDR)")
    form.add_argument("--rosbag2", action="store_true",
                      help="export: the same as a rosbag2 folder OUT (the .mcap and "
                           "metadata.yaml, for `ros2 bag`)")
    p.add_argument("--start", type=seconds, metavar="S",
                   help="cat, export: from S seconds into the recording")
    p.add_argument("--end", type=seconds, metavar="S",
                   help="cat, export: up to S seconds into the recording")
    p = verbs.add("replay", replay, "publish a recording's messages on their keys")
    p.add_argument("file")
    p.add_argument("--rate", type=seconds, default=1.0, help="0: as fast as possible")
    p.add_argument("--topics", action="extend", type=listed, default=[], metavar="GLOB",
                   help="repeatable, or A,B")
    p.add_argument("--exclude", action="extend", type=listed, default=[], metavar="GLOB",
                   help="repeatable, or A,B")
    p.add_argument("--start", type=seconds, metavar="S", help="seconds into the recording")
    p.add_argument("--end", type=seconds, metavar="S")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--start-paused", action="store_true",
                   help="begin paused (space or `zccm replay-control resume` starts it)")
    p.add_argument("--remap", action="extend", type=listed, default=[], metavar="OLD=NEW",
                   help="repeatable, or A,B")
    p.add_argument("--clock", action="store_true", help="also publish the deployment clock")
    p.add_argument("--timing", choices=("log", "stamp"), default="log",
                   help="pace by the log time (wall, as recorded; default) or by each"
                   " message's stamp (the deployment clock)")
    p.add_argument("--replace", action="extend", type=listed, default=[], metavar="INSTANCE",
                   help="launch the recorded plan with this instance replayed; repeatable,"
                   " or A,B")
    p.add_argument("--out", default="out", metavar="DIR", help="with --replace: results folder")
    p.add_argument("--record", metavar="FILE", help="with --replace: record the new run")
    p.add_argument("--linger", type=seconds, default=2.0, metavar="S",
                   help="with --replace: seconds the graph runs on after the replay")


def record(args: argparse.Namespace) -> int:
    import signal
    import threading

    from zccm.data.recording import Recorder, run_metadata

    inputs = (Path(args.domain),) if args.domain else ()
    path = output_file(args.output, "-o", inputs=inputs)
    session = open_session(load_domain(args.domain))
    metadata = run_metadata(None, args.domain) | {"deployment": args.deployment}
    recorder = Recorder(session, path, deployment=args.deployment, topics=args.topics,
                        exclude=args.exclude, compression=args.compression,
                        split_size_mb=args.split_size, split_duration=args.split_duration,
                        metadata=metadata, inputs=inputs)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    recorder.start()
    print(f"recording {args.deployment} to {args.output} (Ctrl-C to finish; it is"
          f" {args.output}.partial until then)", file=sys.stderr)
    done.wait(args.duration) if args.duration else done.wait()
    stats = recorder.stop()
    session.close()
    for line in stats.summary():
        print(line, file=sys.stderr)
    return 1 if stats.failure else 0


def info(args: argparse.Namespace) -> int:
    from zccm.data.mcapfile import summarise, utc

    found = summarise(Path(args.file))
    channels = found.channel_rows()
    if args.json:
        print(json.dumps({"file": args.file, **found.as_json(metadata=args.plan)}, indent=1))
    else:
        state = "complete" if found.complete else f"unfinished ({found.problem or 'no footer'})"
        print(f"{args.file}: {found.size / 1e6:.1f} MB, {found.messages} messages on"
              f" {len(channels)} channels over {found.duration_s:.3f} s, {state}, compression"
              f" {found.compression}")
        if found.messages:
            print(f"from {utc(found.start_ns)} to {utc(found.end_ns)} (log time, UTC)")
        print(f"{'TOPIC':<52} {'SCHEMA':<34} {'COUNT':>8} {'RATE HZ':>9}")
        for c in channels:
            print(f"{c['topic']:<52} {c['schema']:<34} {c['count']:>8} {c['rate_hz']:>9.1f}")
        if args.plan:
            for name, values in sorted(found.metadata.items()):
                for key, value in values.items():
                    print(f"\n[{name}.{key}]\n{value.rstrip()}")
        elif found.metadata:
            print(f"metadata: {', '.join(sorted(found.metadata))} (--plan shows it)")
    for key, missing in sorted(found.metadata.get("zccm.missing", {}).items()):
        print(f"warning: {key}: {missing} never reached the recorder", file=sys.stderr)
    if not found.complete:
        print(f"\nthe file is unfinished: `zccm mcap recover {args.file} FIXED.mcap` writes a"
              " finished copy", file=sys.stderr)
    return 0


def mcap(args: argparse.Namespace) -> int:
    if args.action == "cat":
        return cat(args)
    if args.output is None:
        raise UsageError(f"zccm mcap {args.action} needs an output: `zccm mcap {args.action}"
                         f"{' --ros2' if args.action == 'export' else ''} IN OUT`")
    if args.action == "export":
        return export(args)
    from zccm.data.mcapfile import recover

    target = output_file(args.output, "OUT", inputs=[args.input])
    written, problem = recover(Path(args.input), target)
    note = f" (the input {problem})" if problem else ""
    print(f"wrote {written} messages to {args.output}{note}")
    return 0


def cat(args: argparse.Namespace) -> int:
    from zccm.data.listing import cat as rows

    printed = 0
    for row in rows(Path(args.input), topics=args.topics, exclude=args.exclude,
                    start=args.start, end=args.end):
        if "problem" in row:
            print(f"warning: {row['problem']}", file=sys.stderr)
            continue
        print(json.dumps(row))
        printed += 1
    if not printed:
        raise ZccmError(f"nothing to print from {args.input}: no message matches --topics,"
                        " --exclude, --start and --end")
    return 0


def export(args: argparse.Namespace) -> int:
    from zccm.cli.playback import progress_lines, recording_span
    from zccm.data.ros2export import LEFT_OUT, SKIPPED, export_rosbag2
    from zccm.data.ros2export import export as to_mcap

    if not args.rosbag2 and not args.ros2:
        raise UsageError("zccm mcap export needs --ros2 (one .mcap) or --rosbag2 (a "
                         "rosbag2 folder)")
    regular_input(args.input, "IN")
    where = {"at": 0.0, "count": 0}

    def progress(at: float, count: int) -> None:
        where["at"], where["count"] = at, count

    selection = {"start": args.start, "end": args.end, "progress": progress}
    with progress_lines("export", recording_span(Path(args.input)),
                        lambda: (where["at"], int(where["count"]), "")):
        if args.rosbag2:
            counts = export_rosbag2(Path(args.input), Path(args.output), **selection)
        else:
            counts = to_mcap(Path(args.input), output_file(args.output, "OUT",
                                                           inputs=[args.input]), **selection)
    made = ", ".join(f"{n} {t}" for t, n in sorted(counts.items())) or "no messages"
    if not set(counts) - {SKIPPED, LEFT_OUT}:  # an empty bag is no export: none is left
        output = Path(args.output)
        shutil.rmtree(output) if args.rosbag2 else output.unlink()
        raise ZccmError(f"nothing exported from {args.input} ({made}): no message within"
                        " --start and --end")
    print(f"wrote {args.output}: {made}")
    return 0


def replay(args: argparse.Namespace) -> int:

    remap = {}
    for item in args.remap:
        old, sep, new = item.partition("=")
        if not sep or not old or not new:
            raise ZccmError(f"--remap {item}: expected OLD=NEW")
        remap[old] = new
    playing = {"rate": args.rate, "topics": args.topics, "exclude": args.exclude,
               "start": args.start, "end": args.end, "remap": remap, "timing": args.timing}
    stats: ReplayStats | None
    if args.replace:
        from zccm.launch.replaying import replay_replacing

        code, stats = replay_replacing(
            Path(args.file), set(args.replace), domain=load_domain(args.domain),
            out_dir=output_folder(args.out, "--out"), linger=args.linger,
            record=output_file(args.record, "--record", inputs=[args.file, args.domain])
            if args.record else None,
            domain_file=args.domain, **playing)
    else:
        code = 0
        domain = load_domain(args.domain)
        session = open_session(domain)
        try:
            missing = join(session, domain)
            if missing:
                print(f"warning: {unlinked(missing, domain.stuck_after)}", file=sys.stderr)
            stats = _play(session, args, playing)
        finally:
            session.close()
    if stats is not None and stats.published == 0 and code == 0:  # selected nothing
        skipped = "; ".join(f"skipped {n}: {reason}" for reason, n in stats.skipped.items())
        raise ZccmError(f"nothing was published from {args.file}: " + (
            skipped or "no message matches --topics, --exclude, --start and --end"))
    if stats is not None:
        print(f"published {stats.published} messages", file=sys.stderr)
        for reason, skipped_count in stats.skipped.items():
            print(f"skipped {skipped_count}: {reason}", file=sys.stderr)
    return code


def _play(session: zenoh.Session, args: argparse.Namespace,
          playing: dict[str, Any]) -> ReplayStats:
    """Play the file with its controls: keys on a terminal, queries on the domain, and a
    progress line every few seconds."""
    from zccm.cli.playback import KEYS, progress_lines, recording_span, terminal_keys
    from zccm.data.replay import PlayControl, Player, player_name, serve_control

    control = PlayControl(paused=args.start_paused)
    name = player_name()
    keyed = sys.stdin.isatty()

    def announce() -> None:
        how = KEYS if keyed else f"`zccm replay-control pause|resume|step --player {name}`"
        state = "paused" if args.start_paused else "playing"
        print(f"replay {name}: {state} {args.file} ({how})", file=sys.stderr, flush=True)

    player = Player(session, Path(args.file), loop=args.loop, clock=args.clock,
                    control=control, announce=announce, **playing)

    def status() -> tuple[float, int, str]:
        return player.span, player.stats.published, ", paused" if control.paused else ""

    served = serve_control(session, control, name,
                           lambda: (args.file, player.span, player.stats.published))
    try:
        with terminal_keys(control), progress_lines(
                "replay", recording_span(Path(args.file)), status):
            return player.run()
    finally:
        served.undeclare()
