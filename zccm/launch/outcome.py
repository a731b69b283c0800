"""What a launch leaves: ``launch.json`` in the results folder, and its summary lines."""

from __future__ import annotations

import json
from pathlib import Path

from zccm.deploy.plan import Plan
from zccm.files import check_output, write_file
from zccm.launch.supervisor import Tracked
from zccm.model.lifecycle import State


def write_outcome(out_dir: Path, plan: Plan, nodes: list[str], tracked: dict[str, Tracked], *,
                  code: int, seconds: float, interrupted: bool, reason: str) -> None:
    """``launch.json`` (``launch-NODE.json`` for a part of the plan): what every instance
    ended as."""
    instances = {
        name: {"type": plan.instances[name].type, "node": plan.instances[name].node,
               "state": t.state, "restarts": t.restarts, "counters": t.counters,
               "result": t.result, "error": t.text}
        for name, t in tracked.items()
    }
    report = {"deployment": plan.name, "nodes": nodes, "exit_code": code,
              "wall_time_s": round(seconds, 3), "interrupted": interrupted,
              "reason": reason, "instances": instances}
    write_file(outcome_file(out_dir, plan, nodes), json.dumps(report, indent=2).encode(),
               "--out", inputs=[plan.source])


def unsuccessful_results(tracked: dict[str, Tracked]) -> list[str]:
    """The instances that finished with a result saying the run failed (a mapping with
    ``success: false``, as the thesis's Experiment reports): a failed experiment is a failed
    launch, so a script or CI that runs it sees it in the exit code."""
    return [name for name, t in tracked.items() if t.state == State.FINISHED.value
            and isinstance(t.result, dict) and t.result.get("success") is False]


def outcome_file(out_dir: Path, plan: Plan, nodes: list[str]) -> Path:
    """Where the outcome goes, checked by the output rule before a launch begins."""
    part = set(nodes) != set(plan.nodes)
    name = f"launch-{'-'.join(nodes)}.json" if part else "launch.json"
    return check_output(out_dir / name, "--out", inputs=[plan.source])


def summary_lines(plan: Plan, names: list[str], tracked: dict[str, Tracked]) -> list[str]:
    """One line per instance: type, node, state, counters, result or error."""
    width = max((len(n) for n in names), default=8)
    type_width = max((len(plan.instances[n].type) for n in names), default=8)
    lines = []
    for name in names:
        t = tracked[name]
        spec = plan.instances[name]
        c = t.counters
        line = (f"{name:<{width}}  {spec.type:<{type_width}}  {spec.node:<8} {t.state:<9}"
                f" in={c.get('received', 0)} out={c.get('sent', 0)}"
                f" dropped={c.get('dropped', 0)} errors={c.get('errors', 0)}"
                f" restarts={t.restarts}")
        if c.get("shm_sent") or c.get("shm_fallbacks"):
            line += f" shm={c.get('shm_sent', 0)} shm_fallbacks={c.get('shm_fallbacks', 0)}"
        if c.get("batches"):  # samples that carried several of its messages
            line += f" batches={c['batches']}"
        if t.result is not None:
            text = json.dumps(t.result)
            line += f" result={text if len(text) < 200 else text[:197] + '...'}"
        if t.text:
            line += f" ({t.text})"
        lines.append(line)
    return lines
