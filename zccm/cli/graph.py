"""`zccm graph`: a plan's component graph, as Graphviz DOT or drawn (PNG, SVG, PDF) with
matplotlib, so a picture needs nothing beyond zccm's own install.

The drawing puts each node (host) in a band of its own, its instances left to right by how many
event connections lie between them and the plan's first sources; facet connections are
dashed."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from zccm.cli.arguments import Verbs, output_file, plan_arguments
from zccm.deploy.plan import Endpoint, Plan, load_plan
from zccm.errors import UsageError
from zccm.files import write_file, written

if TYPE_CHECKING:
    from matplotlib.axes import Axes

FORMATS = ("dot", "gv", "", "png", "svg", "pdf")  # a name without a suffix: DOT
BOX_WIDTH, BOX_HEIGHT, COLUMN, ROW = 1.7, 0.6, 2.6, 1.1


def add_verbs(verbs: Verbs) -> None:
    p = verbs.add("graph", graph, "draw a plan's component graph (DOT, PNG, SVG)",
                  domain=False)
    plan_arguments(p)
    p.add_argument("-o", "--output", help="write to FILE: .dot (Graphviz), or .png, .svg, .pdf"
                   " drawn by zccm")


def graph(args: argparse.Namespace) -> int:
    plan = load_plan(args.plan, overrides=args.set, variables=args.var)
    if args.output is None:
        sys.stdout.write(to_dot(plan))
        return 0
    output = output_file(args.output, "-o", inputs=[args.plan])
    suffix = output.suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        raise UsageError(f"-o {args.output}: unknown format '{suffix}' (use .dot, .png, .svg"
                         " or .pdf)")
    if suffix in ("dot", "gv", ""):
        write_file(output, to_dot(plan).encode(), "-o")
    else:
        draw(plan, output, suffix)
    print(f"wrote {output}")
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
                         f'[label="{_label(plan, source, sink, "->")}"];')
    for user, provider in plan.facets.items():
        lines.append(f'  "{user.instance}" -> "{provider.instance}" [style=dashed, '
                     f'arrowhead=odot, color="#aa5500", label="{user.port} uses {provider.port}"];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def _label(plan: Plan, source: Endpoint, sink: Endpoint, arrow: str) -> str:
    """A connection's ports, and what it does to its messages (sample, delay, ...)."""
    effects = plan.effects.get((source, sink))
    said = effects.describe() if effects is not None else ""
    return f"{source.port} {arrow} {sink.port}" + (f" [{said}]" if said else "")


def ranks(plan: Plan) -> dict[str, int]:
    """Each instance's column: the longest chain of event connections that leads to it, once
    the connections that close a cycle (found depth first, in the plan's order) are set
    aside, so data flows left to right."""
    feeds: dict[str, list[str]] = {name: [] for name in plan.instances}
    for source, sinks in plan.events.items():
        for sink in sinks:
            if sink.instance != source.instance and sink.instance not in feeds[source.instance]:
                feeds[source.instance].append(sink.instance)
    forward: dict[str, list[str]] = {name: [] for name in plan.instances}
    finished: list[str] = []
    state: dict[str, str] = {}

    def visit(name: str) -> None:
        state[name] = "open"
        for target in feeds[name]:
            if state.get(target) != "open":
                forward[name].append(target)
                if target not in state:
                    visit(target)
        state[name] = "done"
        finished.append(name)

    for name in plan.instances:
        if name not in state:
            visit(name)
    rank = dict.fromkeys(plan.instances, 0)
    for name in reversed(finished):  # a topological order of the forward connections
        for target in forward[name]:
            rank[target] = max(rank[target], rank[name] + 1)
    return rank


def positions(plan: Plan) -> tuple[dict[str, tuple[float, float]], dict[str, tuple[float, float]]]:
    """Where each instance's box is centred, and each node's band (its top and bottom)."""
    rank = ranks(plan)
    centre: dict[str, tuple[float, float]] = {}
    bands: dict[str, tuple[float, float]] = {}
    top = 0.0
    for node in plan.nodes:
        by_column: dict[int, int] = {}
        for name in plan.instances_on(node):
            row = by_column.get(rank[name], 0)
            by_column[rank[name]] = row + 1
            centre[name] = (rank[name] * COLUMN, top - 0.9 - row * ROW)
        rows = max(by_column.values(), default=1)
        bands[node] = (top, top - 0.4 - rows * ROW)
        top = bands[node][1] - 0.5
    return centre, bands


def draw(plan: Plan, output: Path, suffix: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    centre, bands = positions(plan)
    columns = max((x for x, _ in centre.values()), default=0.0) / COLUMN + 1
    depth = -min((bottom for _, bottom in bands.values()), default=-1.0)
    figure, axes = plt.subplots(figsize=(max(columns * 2.6, 5.0), max(depth * 1.1, 2.5) + 0.6))
    left, right = -BOX_WIDTH, (columns - 1) * COLUMN + BOX_WIDTH
    for node, (top, bottom) in bands.items():
        axes.add_patch(plt.Rectangle((left, bottom), right - left, top - bottom, fill=False,
                                     linestyle="--", edgecolor="#8899aa"))
        axes.text(left + 0.08, top - 0.08, f"node {node}", va="top", fontsize=9,
                  color="#556677")
    events: dict[tuple[str, str], list[str]] = {}
    for source, sinks in plan.events.items():
        for sink in sinks:
            events.setdefault((source.instance, sink.instance), []).append(
                _label(plan, source, sink, "→"))
    for (start, end), labels in events.items():
        _arrow(axes, centre[start], centre[end], "\n".join(labels), "#334455", "-")
    for user, provider in plan.facets.items():
        _arrow(axes, centre[user.instance], centre[provider.instance],
               f"{user.port} uses {provider.port}", "#aa5500", "--")
    for name, (x, y) in centre.items():
        axes.add_patch(plt.Rectangle((x - BOX_WIDTH / 2, y - BOX_HEIGHT / 2), BOX_WIDTH,
                                     BOX_HEIGHT, facecolor="#eef3fb", edgecolor="#334455",
                                     zorder=3))
        axes.text(x, y + 0.08, name, ha="center", va="center", fontsize=10, zorder=4,
                  weight="bold")
        axes.text(x, y - 0.14, plan.instances[name].type, ha="center", va="center",
                  fontsize=8, zorder=4, color="#445566")
    axes.set_xlim(left - 0.2, right + 0.2)
    axes.set_ylim(-depth - 0.2, 0.3)
    axes.set_title(f"plan {plan.name}: solid, events (source → sink); dashed, facets"
                   " (receptacle uses facet)", fontsize=10)
    axes.set_axis_off()
    figure.tight_layout()
    with written(output) as stream:
        figure.savefig(stream, format=suffix, dpi=110)
    plt.close(figure)


def _arrow(axes: Axes, start: tuple[float, float], end: tuple[float, float], label: str,
           colour: str, style: str) -> None:
    from matplotlib.patches import FancyArrowPatch

    if start == end:
        return
    bend = 0.25 if start[0] >= end[0] else 0.12  # backward edges arc wider than forward ones
    axes.add_patch(FancyArrowPatch(start, end, connectionstyle=f"arc3,rad={bend}",
                                   arrowstyle="-|>", mutation_scale=12, color=colour,
                                   linestyle=style, lw=1.0, shrinkA=22, shrinkB=22, zorder=2))
    x = (start[0] + end[0]) / 2 + bend * (end[1] - start[1]) / 2
    y = (start[1] + end[1]) / 2 - bend * (end[0] - start[0]) / 2
    axes.text(x, y, label, ha="center", va="center", fontsize=6.5, color=colour, zorder=5,
              bbox={"boxstyle": "round,pad=0.1", "facecolor": "white", "edgecolor": "none",
                    "alpha": 0.8})
