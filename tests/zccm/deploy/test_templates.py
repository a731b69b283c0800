"""Plan variables and repeats: N said once, every copy checked, and a mistake in any copy
named at the template's line with the value of the repeat variable."""

from __future__ import annotations

from pathlib import Path

import pytest

from zccm.deploy.plan import load_plan
from zccm.deploy.templates import TemplateError, evaluate, substitute
from zccm.errors import PlanError

FLEET = """\
name: fleet
vars: {robots: 3, spacing: 2}
instances:
  robot${i}:
    type: PioneerSim
    node: host${i}
    repeat: {i: robots}
    attributes: {start: ["${i * spacing}", 0, 0]}
  odometry${i}: {type: Odometry, node: "host${i}", repeat: {i: robots}}
connections:
  - {from: "robot${i}.ticks", to: "odometry${i}.ticks", repeat: {i: robots}}
"""


def _plan(tmp_path: Path, text: str, *variables: str, overrides: list[str] | None = None):
    (tmp_path / "plan.yaml").write_text(text)
    return load_plan(tmp_path / "plan.yaml", overrides=overrides, variables=list(variables))


def test_a_plan_says_n_once_and_the_copies_follow_it(tmp_path: Path) -> None:
    plan = _plan(tmp_path, FLEET)
    assert sorted(plan.instances) == ["odometry0", "odometry1", "odometry2", "robot0",
                                      "robot1", "robot2"]
    assert plan.nodes == ["host0", "host1", "host2"]
    assert plan.instances["robot2"].attributes["start"] == [4, 0, 0]  # a number, not text
    assert {str(s): [str(k) for k in sinks] for s, sinks in plan.events.items()} == {
        f"robot{i}.ticks": [f"odometry{i}.ticks"] for i in range(3)}
    bigger = _plan(tmp_path, FLEET, "robots=20")
    assert len(bigger.instances) == 40 and bigger.variables == ["robots=20"]
    moved = _plan(tmp_path, FLEET, "robots=2", overrides=["robot1.start=[9, 9, 0]"])
    assert moved.instances["robot1"].attributes["start"] == [9, 9, 0]  # --set after expansion


def test_a_mistake_in_one_copy_names_the_template_line_and_the_variable(
        tmp_path: Path) -> None:
    wrong = FLEET.replace('to: "odometry${i}.ticks"', 'to: "odometry${i + 1}.ticks"')
    with pytest.raises(PlanError) as caught:
        _plan(tmp_path, wrong)
    [problem] = caught.value.problems
    assert "plan.yaml:11:" in problem  # the connection's template line
    assert "no instance 'odometry3'" in problem and problem.endswith("(where i = 2)")
    ratio = FLEET.replace('start: ["${i * spacing}", 0, 0]',
                          'start: [0, 0, 0], wheel_radius_ratio: "${i - 1}"')
    with pytest.raises(PlanError) as caught:
        _plan(tmp_path, ratio)
    first, second = caught.value.problems  # robot0 and robot1; robot2's ratio 1 is fine
    assert "plan.yaml:8:" in first and "plan.yaml:8:" in second
    assert first.endswith("(where i = 0)") and second.endswith("(where i = 1)")
    assert "instances.robot1.attributes.wheel_radius_ratio" in second


@pytest.mark.parametrize(("change", "said"), [
    (("robots=2", "robot=1"), "--var robot=1: the plan declares no variable 'robot'"),
    (("robots",), "--var robots: expected NAME=VALUE"),
    (("robots=three",), "a repeat's bound is a whole number"),
])
def test_a_variable_that_cannot_be_used_is_refused(tmp_path: Path, change: tuple[str, ...],
                                                   said: str) -> None:
    with pytest.raises(PlanError, match=said):
        _plan(tmp_path, FLEET, *change)


def test_two_copies_of_one_name_and_an_unbounded_repeat_are_refused(tmp_path: Path) -> None:
    twice = FLEET.replace("odometry${i}: {type", "robot${i}x: {type").replace(
        "robot${i}x", "robot${i // 2}").replace('to: "odometry${i}.ticks", repeat: {i: robots}',
                                               'to: "robot0.ticks"')
    with pytest.raises(PlanError, match="makes instance 'robot0' a second time"):
        _plan(tmp_path, twice)
    huge = FLEET.replace("repeat: {i: robots}\n", "repeat: {i: 100000}\n", 1)
    with pytest.raises(PlanError, match="makes 100000 copies; at most 10000"):
        _plan(tmp_path, huge)


def test_a_flow_mapping_with_a_bare_reference_is_told_to_quote_it(tmp_path: Path) -> None:
    bare = FLEET.replace('node: "host${i}"', "node: host${i}")
    with pytest.raises(PlanError, match=r'is written in quotes: "robot\$\{i\}"'):
        _plan(tmp_path, bare)


def test_references_are_integer_arithmetic_on_variables_only() -> None:
    scope = {"i": 3, "robots": 5, "name": "r"}
    assert evaluate("i + 1", scope) == 4 and evaluate("robots // 2 - i % 2", scope) == 1
    assert substitute({"robot${i}": ["${i * 2}", "x${i}y", "${name}"]}, scope) == {
        "robot3": [6, "x3y", "r"]}
    assert evaluate("-0.3 * i", scope) == pytest.approx(-0.9) and evaluate("i / 2", scope) == 1.5
    for text, said in (("j", "no variable 'j'"), ("i ** 2", "only variables, numbers"),
                       ("__import__('os')", "only variables"), ("i // 0", "division by zero"),
                       ("name + 1", "Add is on numbers only"), ("i +", "not an expression"),
                       ("1.5 % 1", "Mod is on whole numbers only")):
        with pytest.raises(TemplateError, match=said):
            evaluate(text, scope)


def test_several_repeat_variables_make_every_combination(tmp_path: Path) -> None:
    pairs = """\
name: pairs
vars: {n: 3}
instances:
  talker${i}: {type: "demo_components:Talker", repeat: {i: n}}
  listener${j}: {type: "demo_components:Listener", repeat: {j: [1, n]}}
connections:
  - {from: "talker${i}.count", to: "listener${j}.count", repeat: {i: n, j: [1, n]}}
"""
    from tests.conftest import PLANS

    (tmp_path / "demo_components.py").write_text((PLANS / "demo_components.py").read_text())
    plan = _plan(tmp_path, pairs)
    assert sorted(plan.instances) == ["listener1", "listener2", "talker0", "talker1",
                                      "talker2"]
    assert sum(len(sinks) for sinks in plan.events.values()) == 6


def test_an_expendable_instance_blocks_no_one_and_cannot_be_the_clock(tmp_path: Path) -> None:
    from zccm.launch.supervisor import _upstream

    fleet = _plan(tmp_path, FLEET.replace("    repeat: {i: robots}\n",
                                          "    repeat: {i: robots}\n    expendable: true\n",
                                          1).replace(
        "  odometry${i}: {type: Odometry,", "  odometry${i}: {expendable: true, type: Odometry,")
        + "  - {from: robot1.pose, to: odometry0.ticks}\n".replace("pose", "ticks"))
    assert all(fleet.instances[f"robot{i}"].expendable for i in range(3))
    assert _upstream(fleet)["odometry0"] == set()  # it takes from robots it can do without
    clocked = FLEET.replace("vars:", "clock: {source: robot0, rate: max}\nvars:").replace(
        "    repeat: {i: robots}\n", "    repeat: {i: robots}\n    expendable: true\n", 1)
    with pytest.raises(PlanError, match="the clock's source cannot be expendable"):
        _plan(tmp_path, clocked)
