"""`zccm layout`: Foxglove layouts checked before anyone opens them, and moved to another
deployment's topics."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from zccm.cli.arguments import Verbs, deployment, output_file
from zccm.data.layout import (
    channel_schemas,
    layout_entries,
    layout_problems,
    load_layout,
    parse_message_path,
    plan_channels,
    renamed,
)
from zccm.deploy.plan import load_plan
from zccm.errors import ZccmError
from zccm.files import write_file


def add_verbs(verbs: Verbs) -> None:
    p = verbs.add("layout", layout, "Foxglove layouts: check LAYOUT [RECORDING] (every message"
                  " path parses as Foxglove reads it; with a recording, every topic and field is"
                  " in it), rename LAYOUT DEPLOYMENT -o OUT (the same panels for another plan)",
                  domain=False)
    p.add_argument("action", choices=("check", "rename"))
    p.add_argument("layout", help="a Foxglove layout (JSON)")
    p.add_argument("target", nargs="?", metavar="RECORDING|PLAN|DEPLOYMENT",
                   help="check: a recording (.mcap) or a plan (.yaml) to check topics and"
                   " fields against; rename: the deployment whose topics the new layout shows")
    p.add_argument("-o", "--output", metavar="FILE", help="rename: the layout to write")


def layout(args: argparse.Namespace) -> int:
    path = Path(args.layout)
    loaded = load_layout(path)
    if args.action == "rename":
        if args.target is None or args.output is None:
            raise ZccmError("layout rename: give the deployment and -o FILE, e.g. `zccm layout"
                            " rename deployments/foxglove_h1.json thesis-h1-arcos -o my.json`")
        new = deployment(args.target)
        old = {topic.split("/")[1] for topic in _topics(loaded)}
        if len(old) != 1:
            raise ZccmError(f"{path}: shows the topics of {len(old)} deployments"
                            f" ({', '.join(sorted(old)) or 'none'}); rename takes a layout of one")
        output = output_file(args.output, "-o", inputs=[path])
        write_file(output, json.dumps(renamed(loaded, old.pop(), new), indent=1).encode(), "-o")
        print(f"wrote {output}")
        return 0
    channels = None
    if args.target and Path(args.target).suffix in (".yaml", ".yml"):
        channels = plan_channels(load_plan(args.target))
    elif args.target:
        channels = channel_schemas(Path(args.target))
    problems = layout_problems(loaded, channels=channels, against=args.target or "")
    for problem in problems:
        print(f"{path}: {problem}")
    against = f" against {args.target}" if args.target else ""
    if problems:
        print(f"{path}: {len(problems)} problem(s){against}")
        return 1
    print(f"{path}: every message path parses{f' and is in {args.target}' if against else ''}")
    return 0


def _topics(loaded: dict[str, Any]) -> set[str]:
    found = set()
    for entry in layout_entries(loaded):
        topic = parse_message_path(entry.text).topic if entry.is_path else entry.text
        if topic.startswith("zccm/"):
            found.add(topic)
    return found
