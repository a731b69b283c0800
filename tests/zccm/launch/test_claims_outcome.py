"""A launch's claim on its nodes and what it leaves behind, without launching: two launchers
of one node on two sessions, and launch.json from what was tracked."""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

import pytest
import zenoh

from tests.conftest import PLANS, wait_for
from zccm.deploy.domain import Domain
from zccm.deploy.plan import load_plan
from zccm.errors import LaunchError
from zccm.launch import claims
from zccm.launch.claims import claim, take_on_machine
from zccm.launch.outcome import summary_lines, write_outcome
from zccm.launch.supervisor import Tracked
from zccm.wire import keys


def test_the_first_claim_on_a_node_wins_until_it_is_let_go(
        sessions: tuple[zenoh.Session, zenoh.Session]) -> None:
    plan = load_plan(PLANS / "two_nodes.yaml")
    first, second = sessions
    def claims_seen() -> int:  # a declaration reaches the other session a moment later
        return sum(reply.ok is not None for reply in second.liveliness().get(
            keys.launch_claims(plan.name), timeout=5))

    mine, tokens = claim(first, plan, ["robot"])
    wait_for(lambda: claims_seen() == 1)
    with pytest.raises(LaunchError, match=r"two-nodes is already live: node robot is launched"
                                          r" on \S+ at 20\d\d-\d\d-\d\d .*ZCCM_PORT=PORT"):
        claim(second, plan, ["robot"])
    _, others = claim(second, plan, ["station"])  # another node is free
    for token in [*tokens, *others]:
        token.undeclare()
    wait_for(lambda: claims_seen() == 0)
    _, again = claim(second, plan, ["robot"])
    for token in again:
        token.undeclare()
    assert mine


def test_a_node_is_locked_on_this_machine_for_one_launcher_at_a_time(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernel's lock decides, not timing: a second claim is refused at once, naming who
    holds the node, and the node is free again as soon as the holder lets go."""
    monkeypatch.setattr(claims, "LOCKS", tmp_path)
    plan = load_plan(PLANS / "two_nodes.yaml")
    first = take_on_machine(Domain(), plan, ["robot", "station"])
    with pytest.raises(LaunchError) as refused:
        take_on_machine(Domain(), plan, ["station"])
    text = str(refused.value)
    assert f"node station is launched from {plan.source} on {socket.gethostname()}" in text
    assert f"(pid {os.getpid()})" in text and "--domain FILE" in text
    first.release()
    again = take_on_machine(Domain(), plan, ["station"])
    again.release()


def test_another_domain_port_is_another_claim(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(claims, "LOCKS", tmp_path)
    plan = load_plan(PLANS / "two_nodes.yaml")
    monkeypatch.setenv("ZCCM_PORT", "17001")
    held = take_on_machine(Domain(), plan, ["robot"])
    monkeypatch.setenv("ZCCM_PORT", "17002")
    beside = take_on_machine(Domain(), plan, ["robot"])
    held.release()
    beside.release()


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
