"""`zccm graph`: a plan's component graph as Graphviz DOT (PNG or SVG when `dot` is here)."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from zccm.cli.arguments import Verbs, output_file, plan_arguments
from zccm.deploy.plan import Plan, load_plan
from zccm.errors import ZccmError
from zccm.files import write_file, written


def add_verbs(verbs: Verbs) -> None:
    p = verbs.add("graph", graph, "draw a plan's component graph (DOT, PNG, SVG)",
                  domain=False)
    plan_arguments(p)
    p.add_argument("-o", "--output", help="write to FILE (.dot, .png, .svg, .pdf)")


def graph(args: argparse.Namespace) -> int:
    dot = to_dot(load_plan(args.plan, args.set))
    if args.output is None:
        sys.stdout.write(dot)
        return 0
    try:
        print(f"wrote {render(dot, output_file(args.output, '-o', inputs=[args.plan]))}")
    except (ValueError, FileNotFoundError, subprocess.CalledProcessError) as exc:
        raise ZccmError(str(exc)) from None
    return 0


def to_dot(plan: Plan) -> str:
    lines = [f'digraph "{plan.name}" {{', "  rankdir=LR;",
             '  node [shape=box, style="rounded,filled", fillcolor="#eef3fb",'
             ' fontname="Helvetica"];',
             '  edge [fontname="Helvetica", fontsize=10];']
    for node in plan.nodes:
        lines.append(f'  subgraph "cluster_{node}" {{')
        lines.append(f'    label="node {node}"; style=dashed; color="#8899aa";')
        for name in plan.instances_on(node):
            spec = plan.instances[name]
            lines.append(f'    "{name}" [label="{name}\\n{spec.type}"];')
        lines.append("  }")
    for source, sinks in plan.events.items():
        for sink in sinks:
            lines.append(f'  "{source.instance}" -> "{sink.instance}" '
                         f'[label="{source.port} -> {sink.port}"];')
    for user, provider in plan.facets.items():
        lines.append(f'  "{user.instance}" -> "{provider.instance}" [style=dashed, '
                     f'arrowhead=odot, color="#aa5500", label="{user.port} uses {provider.port}"];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def render(dot: str, output: Path) -> str:
    """Write DOT, or PNG/SVG/PDF through graphviz's `dot`; returns what was written."""
    suffix = output.suffix.lower().lstrip(".")
    if suffix in ("dot", "gv", ""):
        write_file(output, dot.encode(), "-o")
        return str(output)
    if suffix not in ("png", "svg", "pdf"):
        raise ValueError(f"{output}: unknown format '{suffix}' (use .dot, .png, .svg or .pdf)")
    exe = shutil.which("dot")
    if exe is None:
        raise FileNotFoundError(f"{output}: drawing .{suffix} needs graphviz's `dot`, which is"
                                " not installed (apt install graphviz); `-o NAME.dot` writes"
                                " the graph as DOT")
    with written(output) as stream:
        subprocess.run([exe, f"-T{suffix}"], input=dot.encode(), stdout=stream, check=True)
    return str(output)
