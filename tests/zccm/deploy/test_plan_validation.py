"""Every plan problem is found before launch and named with file, line and key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from textwrap import dedent

import pytest

from tests.conftest import ROOT
from zccm.deploy.plan import load_plan
from zccm.errors import PlanError


def problems_of(tmp_path: Path, text: str, overrides: list[str] | None = None) -> list[str]:
    path = tmp_path / "plan.yaml"
    path.write_text(dedent(text).lstrip())
    with pytest.raises(PlanError) as caught:
        load_plan(path, overrides=overrides)
    return caught.value.problems


GOOD = """
name: good
instances:
  talker: {type: "demo_components:Talker"}
  listener: {type: "demo_components:Listener"}
connections:
  - {from: talker.count, to: listener.count}
"""


def test_a_good_plan_loads(tmp_path: Path) -> None:
    path = tmp_path / "plan.yaml"
    path.write_text(GOOD)
    plan = load_plan(path)
    assert list(plan.instances) == ["talker", "listener"]
    assert [str(s) for s in plan.events[next(iter(plan.events))]] == ["listener.count"]


SHIPPED = sorted(p for p in (ROOT / "deployments").glob("*.yaml") if "domain" not in p.name)


@pytest.mark.parametrize("plan", SHIPPED, ids=[p.name for p in SHIPPED])
def test_every_shipped_plan_validates(plan: Path, tmp_path: Path) -> None:
    overrides = []
    if plan.name.endswith("_ppo.yaml"):  # its policy is trained, not shipped: stand one in
        (tmp_path / "policy.zip").write_bytes(b"")
        overrides = [f"controller.policy={tmp_path / 'policy.zip'}"]
    assert load_plan(plan, overrides=overrides).instances


def test_unknown_type(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          a: {type: NoSuchComponent}
        """)
    assert "plan.yaml:3:" in problem and "instances.a.type" in problem
    assert "unknown component type 'NoSuchComponent'" in problem


def test_unknown_module_class(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          a: {type: "demo_components:Nope"}
        """)
    assert ":3:" in problem and "'Nope' in 'demo_components' is not a Component" in problem


def test_unknown_port_lists_the_ports_there_are(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          talker: {type: "demo_components:Talker"}
          listener: {type: "demo_components:Listener"}
        connections:
          - {from: talker.counts, to: listener.count}
        """)
    assert ":6:" in problem and "connections[0].from" in problem
    assert "has no port 'counts'" in problem and "count (source)" in problem


def test_type_mismatch(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          odd: {type: "demo_components:Oddball"}
          listener: {type: "demo_components:Listener"}
        connections:
          - {from: odd.other, to: listener.count}
        """)
    assert ":6:" in problem and "connections[0].to" in problem
    assert "type mismatch: odd.other sends demo_components.Other" in problem
    assert "listener.count expects demo_components.Count" in problem


def test_sink_with_two_sources_of_different_types(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          talker: {type: "demo_components:Talker"}
          odd: {type: "demo_components:Oddball"}
          listener: {type: "demo_components:Listener"}
        connections:
          - {from: talker.count, to: listener.count}
          - {from: odd.other, to: [listener.count]}
        """)
    assert ":8:" in problem and "connections[1].to[0]" in problem
    assert "it also receives from talker.count" in problem


def test_wrong_port_kind(tmp_path: Path) -> None:
    problems = problems_of(tmp_path, """
        name: p
        instances:
          talker: {type: "demo_components:Talker"}
          listener: {type: "demo_components:Listener"}
        connections:
          - {from: listener.count, to: talker.count}
        """)
    assert len(problems) == 2
    assert "'listener.count' is a sink; 'from' needs source" in problems[0]
    assert "'talker.count' is a source; 'to' needs sink" in problems[1]


def test_attribute_that_fails_validation(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          talker:
            type: "demo_components:Talker"
            attributes:
              rate: fast
        """)
    assert "plan.yaml:6:" in problem and "instances.talker.attributes.rate" in problem
    assert "valid number" in problem and "'fast'" in problem


def test_unknown_attribute(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          talker: {type: "demo_components:Talker", attributes: {speed: 3}}
        """)
    assert ":3:" in problem and "attributes.speed: unknown key" in problem


def test_duplicate_instance(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          talker: {type: "demo_components:Talker"}
          talker: {type: "demo_components:Talker"}
        """)
    assert "plan.yaml:4:" in problem and "instances.talker: duplicate key" in problem
    assert "first defined on line 3" in problem


def test_dangling_connection(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          talker: {type: "demo_components:Talker"}
        connections:
          - {from: talker.count, to: ghost.count}
        """)
    assert ":5:" in problem and "dangling connection: no instance 'ghost'" in problem


def test_interface_mismatch(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          calc: {type: "demo_components:Calculator"}
          unbound: {type: "demo_components:Unbound"}
        connections:
          - {uses: unbound.echo, provides: calc.arithmetic}
        """)
    assert ":6:" in problem and "interface mismatch" in problem
    assert "demo_components.Echoer" in problem and "demo_components.Arithmetic" in problem


def test_cycle_of_synchronous_calls(tmp_path: Path) -> None:
    (tmp_path / "cyclic.py").write_text(dedent("""
        from zccm import Component, Facet, Receptacle
        from demo_components import Echoer

        class Ping(Component):
            echo = Facet(Echoer)
            peer = Receptacle(Echoer)

            def echo(self, text: str) -> str:
                return text
        """).replace("    echo = Facet", "    service = Facet"))
    problems = problems_of(tmp_path, """
        name: p
        instances:
          a: {type: "cyclic:Ping"}
          b: {type: "cyclic:Ping"}
        connections:
          - {uses: a.peer, provides: b.service}
          - {uses: b.peer, provides: a.service}
        """)
    [problem] = problems
    assert "cycle of synchronous facet calls" in problem
    assert "a.peer -> b.service" in problem and "b.peer -> a.service" in problem


def test_structure_errors(tmp_path: Path) -> None:
    problems = problems_of(tmp_path, """
        name: p
        colour: blue
        instances:
          a: {type: "demo_components:Talker", restart: sometimes}
        """)
    text = "\n".join(problems)
    assert "plan.yaml:2:" in text and "colour: unknown key" in text
    assert "plan.yaml:4:" in text and "instances.a.restart" in text and "'sometimes'" in text


def test_invalid_yaml_names_the_line(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        instances:
          a: {type: x
        b: [
        """)
    assert "plan.yaml:" in problem and "invalid YAML" in problem


def test_clock_source_must_exist(tmp_path: Path) -> None:
    [problem] = problems_of(tmp_path, """
        name: p
        clock: {source: nobody, rate: 5}
        instances:
          a: {type: "demo_components:Talker"}
        """)
    assert ":2:" in problem and "no instance 'nobody' to be the clock source" in problem


def test_clock_lead_must_span_two_steps(tmp_path: Path) -> None:
    plan = """
        name: p
        clock: {source: a, rate: 5, step: 0.01, lead: 0.01}
        instances:
          a: {type: "demo_components:Talker"}
        """
    [problem] = problems_of(tmp_path, plan)
    assert ":2:" in problem and "clock.lead" in problem
    assert "lead 0.01 s must be 0 (exact), at least two steps (0.02 s)" in problem
    path = tmp_path / "plan.yaml"
    clock = load_plan(path, overrides=["clock.lead=null", "clock.rate=7"]).clock
    assert clock is not None and clock.lead is None and clock.rate == 7
    [problem] = problems_of(tmp_path, plan, ["clock.lead=0.001"])
    assert problem.startswith("--set clock.lead:") and "at least two steps" in problem


def test_clock_rate_max_runs_unpaced_and_needs_a_lockstep(tmp_path: Path) -> None:
    plan = """
        name: p
        clock: {source: a, rate: max, step: 0.001}
        instances:
          a: {type: "demo_components:Talker"}
        """
    (tmp_path / "plan.yaml").write_text(dedent(plan).lstrip())  # no tick bound unpaced
    clock = load_plan(tmp_path / "plan.yaml", overrides=[]).clock
    assert clock is not None and clock.rate is None and clock.lead == 0.05
    exact = load_plan(tmp_path / "plan.yaml", overrides=["clock.lead=0"]).clock
    assert exact is not None and exact.lead == 0
    [problem] = problems_of(tmp_path, plan, ["clock.lead=null"])
    assert "a free-running clock (lead: null) needs a rate" in problem
    [problem] = problems_of(tmp_path, plan, ["clock.rate=fast"])
    assert problem.startswith("--set clock.rate:")


def test_set_overrides_are_validated_like_the_file(tmp_path: Path) -> None:
    path = tmp_path / "plan.yaml"
    path.write_text(GOOD)
    plan = load_plan(path, overrides=["talker.rate=5", "talker.limit=7"])
    assert plan.instances["talker"].attributes["rate"] == 5.0
    [problem] = problems_of(tmp_path, GOOD, ["talker.rate=[1, 2]"])
    assert problem.startswith("--set talker.rate:") and "valid number" in problem
    [problem] = problems_of(tmp_path, GOOD, ["ghost.rate=1"])
    assert "--set ghost.rate=1: no instance 'ghost'" in problem
    [problem] = problems_of(tmp_path, GOOD, ["talker=1"])
    assert "expected INSTANCE.ATTR=VALUE" in problem


def test_validate_command_exit_codes(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: p\ninstances:\n  a: {type: Nope}\n")
    env_path = str(ROOT / "tests" / "plans")
    result = subprocess.run([sys.executable, "-m", "zccm", "validate", str(bad)],
                            capture_output=True, text=True, cwd=env_path)
    assert result.returncode == 2
    assert f"error: {bad}:3:" in result.stderr and "Traceback" not in result.stderr
    good = ROOT / "tests" / "plans" / "talk.yaml"
    result = subprocess.run([sys.executable, "-m", "zccm", "validate", str(good)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "ok (4 instances" in result.stdout
    missing = subprocess.run([sys.executable, "-m", "zccm", "validate", str(tmp_path / "no.yaml")],
                             capture_output=True, text=True)
    assert missing.returncode == 2 and "no.yaml: no such file" in missing.stderr
