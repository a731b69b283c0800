"""The `zccm` command: validate, launch, node, and the introspection tools."""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import zenoh

from zccm.deploy.domain import load_domain, open_session, settle
from zccm.errors import PlanError, UsageError, ZccmError, zenoh_reason
from zccm.wire import keys


def _number(text: str, at_least: float, strictly: bool, integer: bool) -> float:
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
    return _number(text, 0.0, False, False)


def positive(text: str) -> float:
    return _number(text, 0.0, True, False)


def count(text: str) -> int:
    return int(_number(text, 1, False, True))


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


def _session_tool(fn: Callable[[zenoh.Session, argparse.Namespace], int]) -> Callable[..., int]:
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
            return fn(session, args)
        finally:
            session.close()

    return run


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    def of(name: str) -> str:
        try:
            return installed(name)
        except PackageNotFoundError:  # run from a source tree that was not installed
            return "unknown"

    return (f"zccm {of('zenoh-ccm')} (eclipse-zenoh {of('eclipse-zenoh')},"
            f" Python {sys.version.split()[0]})")


def cmd_validate(args: argparse.Namespace) -> int:
    from zccm.deploy.plan import load_plan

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


def cmd_certs(args: argparse.Namespace) -> int:
    from zccm.deploy.plan import load_plan
    from zccm.security.certs import make

    if not args.domain:
        raise UsageError("zccm certs needs --domain FILE: the hosts' addresses go into the "
                         "certificates")
    plan = load_plan(args.plan, args.set)
    out = output_folder(args.out, "--out")
    written = make(plan, load_domain(args.domain), out, days=args.days)
    print(f"wrote {len(written)} files to {out}: {', '.join(written)}", file=sys.stderr)
    print(f"give each host {out}/domain.yaml, ca.pem and its own NAME.pem and NAME.key; "
          "keep ca.key to yourself", file=sys.stderr)
    return 0


def cmd_router(args: argparse.Namespace) -> int:
    from zccm.launch.router import serve

    return serve(load_domain(args.domain), args.listen)


def cmd_launch(args: argparse.Namespace) -> int:
    from zccm.deploy.plan import load_plan
    from zccm.launch.launcher import Launcher

    plan = load_plan(args.plan, args.set)
    domain = load_domain(args.domain)
    for warning in plan.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    record = None
    if args.record:
        from zccm.data.recording import Recorder

        metadata = recording_metadata(args.plan, args.set, args.domain, plan.document)
        record = partial(Recorder, path=output_file(args.record, "--record"),
                         deployment=plan.name,
                         metadata=metadata)
    view = None
    if args.view:
        from zccm.data.view import LiveView

        view = partial(LiveView, deployment=plan.name, port=args.view_port, plan=plan)
    launcher = Launcher(plan, domain, output_folder(args.out, "--out"),
                        [args.node] if args.node else None,
                        args.duration, record=record, view=view)
    return launcher.run()


def recording_metadata(plan_path: str | None, overrides: list[str], domain_path: str | None,
                       document: dict[str, Any] | None) -> dict[str, str]:
    """What a recording stores about what produced it."""
    meta = {"overrides": json.dumps(overrides),
            "domain": Path(domain_path).read_text() if domain_path else "embedded default"}
    if plan_path:
        meta["plan_path"] = str(Path(plan_path).resolve())
        meta["plan"] = Path(plan_path).read_text()
    if document is not None:
        meta["plan_resolved"] = json.dumps(document)
    return meta


def cmd_record(args: argparse.Namespace) -> int:
    import signal
    import threading

    from zccm.data.recording import Recorder

    path = output_file(args.output, "-o")
    session = open_session(load_domain(args.domain))
    metadata = recording_metadata(None, [], args.domain, None)
    metadata["deployment"] = args.deployment
    recorder = Recorder(session, path, args.deployment, args.topics, args.exclude,
                        args.compression, args.split_size, args.split_duration, metadata)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    recorder.start()
    print(f"recording {args.deployment} to {args.output} (Ctrl-C to finish)", file=sys.stderr)
    done.wait(args.duration) if args.duration else done.wait()
    stats = recorder.stop()
    session.close()
    print(f"recorded {stats.written} messages to {', '.join(map(str, stats.files))}",
          file=sys.stderr)
    if stats.undecodable:
        print(f"skipped {stats.undecodable} messages that did not decode as their type",
              file=sys.stderr)
    return 0


def _utc(ns: int) -> str:
    from datetime import UTC, datetime

    return datetime.fromtimestamp(ns / 1e9, UTC).isoformat(timespec="milliseconds")


def cmd_info(args: argparse.Namespace) -> int:
    from zccm.data.mcapfile import summarise

    found = summarise(Path(args.file))
    span = (found.end_ns - found.start_ns) / 1e9
    state = "complete" if found.complete else f"unfinished ({found.problem or 'no footer'})"
    channels = []
    for channel in sorted(found.channels.values(), key=lambda c: c.topic):
        seconds = (channel.last_ns - channel.first_ns) / 1e9
        rate = (channel.count - 1) / seconds if seconds > 0 and channel.count > 1 else 0.0
        channels.append({"topic": channel.topic, "schema": channel.schema,
                         "encoding": channel.encoding, "count": channel.count,
                         "rate_hz": round(rate, 3)})
    if args.json:
        print(json.dumps({
            "file": args.file, "size_bytes": found.size, "messages": found.messages,
            "start": _utc(found.start_ns) if found.messages else None,
            "end": _utc(found.end_ns) if found.messages else None, "duration_s": span,
            "compression": found.compression, "complete": found.complete,
            "problem": found.problem, "channels": channels,
            **({"metadata": found.metadata} if args.plan else {})}, indent=1))
    else:
        print(f"{args.file}: {found.size / 1e6:.1f} MB, {found.messages} messages on"
              f" {len(channels)} channels over {span:.3f} s, {state}, compression"
              f" {found.compression}")
        if found.messages:
            print(f"from {_utc(found.start_ns)} to {_utc(found.end_ns)} (log time, UTC)")
        print(f"{'TOPIC':<52} {'SCHEMA':<34} {'COUNT':>8} {'RATE HZ':>9}")
        for c in channels:
            print(f"{c['topic']:<52} {c['schema']:<34} {c['count']:>8} {c['rate_hz']:>9.1f}")
        if args.plan:
            for name, values in sorted(found.metadata.items()):
                for key, value in values.items():
                    print(f"\n[{name}.{key}]\n{value.rstrip()}")
        elif found.metadata:
            print(f"metadata: {', '.join(sorted(found.metadata))} (--plan shows it)")
    if not found.complete:
        print(f"\nthe file is unfinished: `zccm mcap recover {args.file} FIXED.mcap` writes a"
              " finished copy", file=sys.stderr)
    return 0


def cmd_mcap(args: argparse.Namespace) -> int:
    if args.action == "export":
        from zccm.data.ros2export import export

        if not args.ros2:
            raise UsageError("zccm mcap export needs --ros2 (the one format it writes)")
        counts = export(Path(args.input), output_file(args.output, "OUT"))
        made = ", ".join(f"{n} {t}" for t, n in sorted(counts.items())) or "no messages"
        print(f"wrote {args.output}: {made}")
        return 0
    from zccm.data.mcapfile import recover

    written, problem = recover(Path(args.input), output_file(args.output, "OUT"))
    note = f" (the input {problem})" if problem else ""
    print(f"wrote {written} messages to {args.output}{note}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from zccm.data.replay import Player

    remap = {}
    for item in args.remap:
        old, sep, new = item.partition("=")
        if not sep or not old or not new:
            raise ZccmError(f"--remap {item}: expected OLD=NEW")
        remap[old] = new
    if args.replace:
        return replay_replacing(args, remap)
    session = open_session(load_domain(args.domain))
    try:
        settle(session)
        player = Player(session, Path(args.file), args.rate, args.topics, args.exclude,
                        args.start, args.end, args.loop, remap, args.clock, timing=args.timing)
        stats = player.run()
    finally:
        session.close()
    report_replay(stats)
    return 0


def report_replay(stats: Any) -> None:
    print(f"published {stats.published} messages", file=sys.stderr)
    for reason, count in stats.skipped.items():
        print(f"skipped {count}: {reason}", file=sys.stderr)


def replay_replacing(args: argparse.Namespace, remap: dict[str, str]) -> int:
    """Launch the recording's plan without the replaced instances; replay stands in for them."""
    import threading

    from zccm.data.mcapfile import RecordingError, summarise
    from zccm.data.replay import Player
    from zccm.deploy.plan import load_plan
    from zccm.launch.launcher import Launcher

    found = summarise(Path(args.file))
    stored = found.metadata.get("zccm", {})
    source = stored.get("plan_path")
    if not source or not Path(source).exists():
        raise RecordingError(f"{args.file}: --replace needs the recording's plan, and "
                             f"{source or 'no plan'} is not there")
    plan = load_plan(source, json.loads(stored.get("overrides", "[]")))
    replaced = set(args.replace)
    outputs = [keys.outputs(plan.name, name) for name in replaced]
    clock = plan.clock is not None and plan.clock.source in replaced
    outcome: dict[str, Any] = {}

    def play(launcher: Launcher) -> None:
        assert launcher.session is not None

        def run() -> None:
            player = Player(launcher.session, Path(args.file), args.rate, args.topics,
                            args.exclude, args.start, args.end, False, remap, clock,
                            launcher.stop, within=outputs, timing=args.timing)
            try:
                outcome["stats"] = player.run()
            except ZccmError as exc:
                outcome["error"] = str(exc)
            launcher.stop.wait(args.linger)
            launcher.stop.set()

        threading.Thread(target=run, name="zccm-replay", daemon=True).start()

    record = None
    if args.record:
        from zccm.data.recording import Recorder

        metadata = recording_metadata(source, json.loads(stored.get("overrides", "[]")),
                                      args.domain, plan.document)
        metadata["replayed_from"] = str(Path(args.file).resolve())
        record = partial(Recorder, path=output_file(args.record, "--record"),
                         deployment=plan.name,
                         metadata=metadata)
    launcher = Launcher(plan, load_domain(args.domain), output_folder(args.out, "--out"), None,
                        None,
                        record=record, replaced=replaced, on_active=play)
    code = launcher.run()
    if "error" in outcome:
        raise ZccmError(outcome["error"])
    if "stats" in outcome:
        report_replay(outcome["stats"])
    return code


def cmd_node(args: argparse.Namespace) -> int:
    from zccm.launch.nodemanager import serve

    return serve(args.name, load_domain(args.domain))


def cmd_container(args: argparse.Namespace) -> int:
    from zccm.runtime.container import main

    return main()


def cmd_graph(args: argparse.Namespace) -> int:
    from zccm.cli.graph import render, to_dot
    from zccm.deploy.plan import load_plan

    dot = to_dot(load_plan(args.plan, args.set))
    if args.output is None:
        sys.stdout.write(dot)
        return 0
    try:
        print(f"wrote {render(dot, output_file(args.output, '-o'))}")
    except (ValueError, FileNotFoundError, subprocess.CalledProcessError) as exc:
        raise ZccmError(str(exc)) from None
    return 0


@_session_tool
def cmd_list(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.cli.introspect import list_instances

    return list_instances(session, sys.stdout)


@_session_tool
def cmd_ports(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.cli.introspect import show_ports

    return show_ports(session, args.instance, sys.stdout)


@_session_tool
def cmd_echo(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.cli.introspect import echo

    return echo(session, args.key, args.count, sys.stdout, args.timeout)


@_session_tool
def cmd_hz(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.cli.introspect import hz

    return hz(session, args.key, args.duration, sys.stdout, args.every, args.window)


@_session_tool
def cmd_pub(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.cli.introspect import pub

    return pub(session, args.key, args.json, args.type, args.count, args.rate, sys.stdout)


@_session_tool
def cmd_call(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.cli.introspect import call

    return call(session, args.target, args.json, args.timeout, sys.stdout)


@_session_tool
def cmd_config(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.cli.introspect import config

    return config(session, args.action, args.instance, args.attr, args.value, sys.stdout)


@_session_tool
def cmd_topic(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.cli.introspect import topic_info, topic_list

    if args.action == "list":
        return topic_list(session, sys.stdout, args.json)
    if not args.key:
        raise UsageError("zccm topic info needs a KEY (or INSTANCE.PORT)")
    return topic_info(session, args.key, sys.stdout, args.json)


def cmd_interface(args: argparse.Namespace) -> int:
    from zccm.cli.introspect import interface_show
    from zccm.wire.protocol import known_message_types

    if args.action == "list":
        print("\n".join(known_message_types()))
        return 0
    if not args.type:
        raise UsageError("zccm interface show needs a TYPE (`zccm interface list` names them)")
    return interface_show(args.type, sys.stdout)


@_session_tool
def cmd_view(session: zenoh.Session, args: argparse.Namespace) -> int:
    from zccm.data.view import LiveView

    view = LiveView(session, args.deployment, args.host, args.port, args.time)
    print(f"serving {args.deployment if args.deployment != '*' else 'every deployment'} over"
          f" the Foxglove WebSocket protocol at ws://{args.host}:{view.port} (Foxglove: Open"
          " connection, Foxglove WebSocket); Ctrl-C ends it", file=sys.stderr, flush=True)
    try:
        started = time.monotonic()
        while args.duration is None or time.monotonic() - started < args.duration:
            time.sleep(0.2)
    finally:
        view.close()
    return 0


def cmd_doctor(args: argparse.Namespace) -> int:
    from zccm.cli.doctor import doctor

    return doctor(args.domain, sys.stdout, version())


def cmd_completion(args: argparse.Namespace) -> int:
    import shtab

    print(shtab.complete(parser(), shell=args.shell))
    return 0


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="zccm", description=__doc__)
    top.add_argument("--version", action="version", version=version())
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
    p.add_argument("--duration", type=seconds, metavar="S", help="stop after S seconds")
    p.add_argument("--out", default="out", metavar="DIR", help="results folder (default: out)")
    p.add_argument("--record", metavar="FILE", help="record the run to an MCAP file")
    p.add_argument("--view", action="store_true",
                   help="serve the run live to Foxglove (WebSocket, --view-port)")
    p.add_argument("--view-port", type=int, default=8765, metavar="PORT",
                   help="the live view's port (default: 8765; 0: any free one)")
    p = command("record", cmd_record, "record a deployment's messages to MCAP")
    p.add_argument("-o", "--output", default="recording.mcap", metavar="FILE")
    p.add_argument("--deployment", default="*", metavar="NAME", help="default: every one")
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
    p = command("info", cmd_info, "what an MCAP recording holds", False)
    p.add_argument("file")
    p.add_argument("--plan", action="store_true", help="also print the stored plan and metadata")
    p.add_argument("--json", action="store_true", help="the summary as one JSON object")
    p = command("mcap", cmd_mcap, "MCAP file tools: recover IN OUT, export --ros2 IN OUT",
                False)
    p.add_argument("action", choices=("recover", "export"))
    p.add_argument("input")
    p.add_argument("output")
    p.add_argument("--ros2", action="store_true", help="export: standard ROS 2 types (CDR)")
    p = command("replay", cmd_replay, "publish a recording's messages on their keys")
    p.add_argument("file")
    p.add_argument("--rate", type=seconds, default=1.0, help="0: as fast as possible")
    p.add_argument("--topics", action="extend", type=listed, default=[], metavar="GLOB",
                   help="repeatable, or A,B")
    p.add_argument("--exclude", action="extend", type=listed, default=[], metavar="GLOB",
                   help="repeatable, or A,B")
    p.add_argument("--start", type=seconds, metavar="S", help="seconds into the recording")
    p.add_argument("--end", type=seconds, metavar="S")
    p.add_argument("--loop", action="store_true")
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
    p = command("node", cmd_node, "run the node manager of a host")
    p.add_argument("name", help="logical node name")
    command("container", cmd_container, "host instances (started by launch or node)", False)
    p = command("certs", cmd_certs, "make a CA, certificates and a locked-down domain file")
    plan_args(p)
    p.add_argument("--out", required=True, metavar="DIR", help="where the files go")
    p.add_argument("--days", type=count, default=365, help="validity (default: 365)")
    p = command("router", cmd_router, "run a Zenoh router for the domain")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="listen here instead (repeatable); default: the domain's entry")
    p = command("graph", cmd_graph, "draw a plan's component graph (DOT, PNG, SVG)", False)
    plan_args(p)
    p.add_argument("-o", "--output", help="write to FILE (.dot, .png, .svg, .pdf)")
    command("list", cmd_list, "list live instances with node, type and state")
    p = command("ports", cmd_ports, "show an instance's ports and connections")
    p.add_argument("instance", help="INSTANCE or DEPLOYMENT/INSTANCE")
    p = command("echo", cmd_echo, "print the messages on a key, one JSON line each")
    p.add_argument("key", help="key expression or INSTANCE.PORT")
    p.add_argument("--count", type=count, help="exit after N messages")
    p.add_argument("--timeout", type=positive, help="give up after S seconds without a message")
    p = command("hz", cmd_hz, "print the rate of messages on a key")
    p.add_argument("key", help="key expression or INSTANCE.PORT")
    p.add_argument("-w", "--window", type=count, default=10000, metavar="N",
                   help="the rate over the last N messages, as ros2 topic hz (default: 10000)")
    p.add_argument("--every", type=positive, default=1.0, metavar="S",
                   help="report every S seconds (default: 1)")
    p.add_argument("--duration", type=seconds, help="exit after S seconds")
    p = command("pub", cmd_pub, "publish a JSON message on a key")
    p.add_argument("key", help="key or INSTANCE.PORT")
    p.add_argument("json", help="the message as JSON")
    p.add_argument("--type", help="message type name (default: the port's)")
    p.add_argument("--count", type=count, default=1)
    p.add_argument("--rate", type=positive, default=10.0, help="Hz, when --count > 1")
    p = command("call", cmd_call, "call a facet operation: INSTANCE.FACET.OP JSON")
    p.add_argument("target", help="INSTANCE.FACET.OPERATION")
    p.add_argument("json", nargs="?", default="{}", help="arguments as a JSON object")
    p.add_argument("--timeout", type=positive, default=5.0)
    p = command("topic", cmd_topic, "the live data keys: list, or info KEY (type, who"
                " publishes and reads it)")
    p.add_argument("action", choices=("list", "info"))
    p.add_argument("key", nargs="?", help="for info: key or INSTANCE.PORT")
    p.add_argument("--json", action="store_true")
    p = command("interface", cmd_interface, "message types: list, or show TYPE (its JSON"
                " Schema)", False)
    p.add_argument("action", choices=("list", "show"))
    p.add_argument("type", nargs="?", help="for show: a type name, e.g. thesis.Pose2D")
    command("doctor", cmd_doctor, "check the installation, the domain and its clocks")
    p = command("view", cmd_view, "serve the live domain to Foxglove (WebSocket, port 8765)")
    p.add_argument("--deployment", default="*", metavar="NAME", help="default: every one")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default: this"
                   " machine only)")
    p.add_argument("--port", type=int, default=8765, help="0: any free port")
    p.add_argument("--time", choices=("wall", "stamp"), default="wall",
                   help="the log time Foxglove gets: when the view received the message"
                   " (default) or its stamp (the deployment clock)")
    p.add_argument("--duration", type=seconds, metavar="S", help="stop after S seconds")
    p = command("completion", cmd_completion, "print a shell completion script: "
                "zccm completion bash > /etc/bash_completion.d/zccm", False)
    p.add_argument("shell", choices=("bash", "zsh", "tcsh"))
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
    except KeyboardInterrupt:
        return 130
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
