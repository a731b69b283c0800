"""A launch's claim on its nodes and what it leaves behind, without launching: two launchers
of one node on two sessions, and launch.json from what was tracked."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import zenoh

from tests.conftest import PLANS
from zccm.deploy.plan import load_plan
from zccm.errors import LaunchError
from zccm.launch.claims import claim
from zccm.launch.outcome import summary_lines, write_outcome
from zccm.launch.supervisor import Tracked


def test_the_first_claim_on_a_node_wins_until_it_is_let_go(
        sessions: tuple[zenoh.Session, zenoh.Session]) -> None:
    plan = load_plan(PLANS / "two_nodes.yaml")
    first, second = sessions
    mine, tokens = claim(first, plan, ["robot"])
    with pytest.raises(LaunchError, match=r"two-nodes is already live \(being launched on"
                                          r" robot\); stop that launch first"):
        claim(second, plan, ["robot"])
    _, others = claim(second, plan, ["station"])  # another node is free
    for token in [*tokens, *others]:
        token.undeclare()
    _, again = claim(second, plan, ["robot"])
    for token in again:
        token.undeclare()
    assert mine


def test_the_outcome_names_every_instance(tmp_path: Path) -> None:
    plan = load_plan(PLANS / "two_nodes.yaml")
    tracked = {name: Tracked(name, state="passive", counters={"sent": 3})
               for name in plan.instances}
    tracked["listener"].result = {"seen": 40}
    tracked["caller"].state, tracked["caller"].text = "error", "call() raised"
    write_outcome(tmp_path, plan, ["robot"], tracked, code=1, seconds=1.23456,
                  interrupted=False, reason="")
    written = json.loads((tmp_path / "launch-robot.json").read_text())  # a part of the plan
    assert (written["exit_code"], written["wall_time_s"]) == (1, 1.235)
    assert written["instances"]["listener"]["result"] == {"seen": 40}
    assert written["instances"]["caller"]["error"] == "call() raised"
    lines = summary_lines(plan, list(plan.instances), tracked)
    assert len(lines) == 4 and "out=3" in lines[0]
    assert any('result={"seen": 40}' in line for line in lines)
    assert any(line.endswith("(call() raised)") for line in lines)
