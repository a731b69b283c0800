"""One instance's wiring and one node's part, cut from a checked plan: what a container is
sent and all it needs, with the node of every far end."""

from __future__ import annotations

from tests.conftest import PLANS
from zccm.deploy.plan import load_plan
from zccm.deploy.wiring import Link, NodePart
from zccm.security.access import node_keys


def test_a_wiring_names_each_far_end_and_its_node() -> None:
    plan = load_plan(PLANS / "two_nodes.yaml")
    talker = plan.wiring("talker")
    assert (talker.deployment, talker.node, talker.type) == ("two-nodes", "robot",
                                                             "demo_components:Talker")
    assert talker.attributes["rate"] == 100
    assert talker.sinks == {"count": [Link(instance="listener", port="count",
                                           node="station")]}
    listener = plan.wiring("listener")
    assert listener.sources_of("count") == [Link(instance="talker", port="count",
                                                 node="robot")]
    assert listener.sources_of("frame") == []  # a sink with nothing wired still has a key
    caller = plan.wiring("caller")
    assert caller.providers["arithmetic"] == Link(instance="calculator", port="arithmetic",
                                                  node="robot")
    assert plan.wiring("calculator").facets == ["arithmetic"]


def test_a_part_holds_its_instances_in_start_order_and_crosses_as_json() -> None:
    plan = load_plan(PLANS / "two_nodes.yaml")
    part = plan.part("robot", absent=["listener"])
    order = [n for n in plan.start_order() if plan.instances[n].node == "robot"]
    assert [w.instance for w in part.instances] == order
    assert (part.nodes, part.absent, part.clock) == (["robot", "station"], ["listener"], None)
    assert NodePart.model_validate(part.model_dump(mode="json")) == part
    assert [w.instance for w in plan.part("robot", instances=["talker"]).instances] == [
        "talker"]


def test_the_access_rules_come_from_the_part() -> None:
    plan = load_plan(PLANS / "two_nodes.yaml")
    robot, station = node_keys(plan.part("robot")), node_keys(plan.part("station"))
    assert "zccm/two-nodes/talker/count" in robot.publishes
    assert "zccm/two-nodes/talker/count" in station.reads  # the listener's source
    assert "zccm/two-nodes/calculator/arithmetic/*" in robot.serves
    assert "zccm/two-nodes/calculator/arithmetic/*" in station.calls
    assert not robot.calls and "zccm/two-nodes/talker/count" not in robot.reads
