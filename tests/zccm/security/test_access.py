"""What a node's certificate allows across nodes, read from the plan (zccm/security/access.py)."""

from __future__ import annotations

import json
from pathlib import Path

from tests.conftest import ROOT, Processes
from zccm.deploy.plan import load_plan
from zccm.security.access import access_rules, permits, reach
from zccm.wire import keys

DEPLOYMENTS = ROOT / "deployments"


def test_a_node_that_hosts_the_robots_commander_can_drive_the_robot() -> None:
    h1 = reach(load_plan(DEPLOYMENTS / "thesis_h1.yaml"))
    assert "feeds pioneer.command on robot (from controller.command)" in h1["station"]
    camera = reach(load_plan(DEPLOYMENTS / "thesis_camera.yaml"))
    assert not any("pioneer.command" in line for line in camera["station"])
    assert "feeds explorer.observation on robot (from detector.observation)" in camera["station"]
    # what no instance of another node is connected to is reached by nobody
    assert not any("odometry." in line for lines in camera.values() for line in lines
                   if " on robot " in line)


def test_the_rules_let_a_node_do_what_its_instances_do_and_the_operator_everything() -> None:
    rules = access_rules(load_plan(DEPLOYMENTS / "thesis_h1.yaml"))
    command = keys.data("thesis-h1", "controller", "command")
    assert permits(rules, "station", "put", command)  # the controller's own output
    assert not permits(rules, "robot", "put", command)
    assert not permits(rules, "station", "put", keys.data("*", "pioneer", "command"))
    assert not permits(rules, "station", "query", keys.admin("*", "pioneer", "set"))
    assert permits(rules, "operator", "query", keys.admin("*", "pioneer", "set"))
    assert not permits(rules, "stranger", "query", keys.admin("thesis-h1", "mapper", "get"))


def test_a_tool_the_rules_deny_says_denied_before_it_connects(procs: Processes,
                                                              tmp_path: Path) -> None:
    """Zenoh drops a denied message unanswered: on the wire the tool could only say that
    nobody answered, or that nothing confirmed its messages arrived."""
    domain = tmp_path / "domain.yaml"
    rules = access_rules(load_plan(DEPLOYMENTS / "thesis_h1.yaml"))
    domain.write_text(json.dumps({"nodes": {"robot": {"listen": ["tcp/127.0.0.1:1"]}},
                                  "access_control": rules}))
    procs.env["ZCCM_IDENTITY"] = "station"
    for args, key in ((("config", "set", "pioneer", "watchdog", "100"),
                       "query on zccm/*/pioneer/@admin/set"),
                      (("pub", "thesis-h1/pioneer.command", "{}"),
                       "put on zccm/thesis-h1/pioneer/command")):
        result = procs.run(*args, "--domain", str(domain))
        assert result.returncode == 1
        assert f"denied: the access rules of {domain} let 'station' send no {key}" \
               in result.stderr, result.stderr
