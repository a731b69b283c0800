"""Foxglove layouts: message paths read by the rules of Foxglove's message-path grammar, the
shipped layouts checked against their plans, and a layout moved to another deployment."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import ROOT, InProcess
from zccm.data.layout import (
    MessagePathError,
    layout_problems,
    load_layout,
    parse_message_path,
    plan_channels,
    renamed,
)
from zccm.deploy.plan import load_plan

SHIPPED = {"foxglove_camera.json": "thesis_camera.yaml", "foxglove_h1.json": "thesis_h1.yaml"}


@pytest.mark.parametrize(("text", "topic", "fields"), [
    ("/odom.pose.position.x", "/odom", ["pose", "position", "x"]),
    ("zccm/thesis-h1/sensor/observation.s[2]", "zccm/thesis-h1/sensor/observation", ["s"]),
    ("/a/b.items[1:3].x", "/a/b", ["items", "x"]),
    ("/a.items[:].x", "/a", ["items", "x"]),
    ("/a.items[$start:$end]", "/a", ["items"]),
    ("/diag.status{level==2}.name", "/diag", ["status", "name"]),
    ("/diag{header.frame_id=='map'}", "/diag", []),
    ("/a.x.@derivative", "/a", ["x"]),
    ("/a.x.@mul(2, $scale)", "/a", ["x"]),
    ('"zccm/plan/@log"', "zccm/plan/@log", []),
    ('"zccm/p/x/@admin/event/progress".result', "zccm/p/x/@admin/event/progress", ["result"]),
    ('/a."odd field".b', "/a", ["odd field", "b"]),
])
def test_paths_foxglove_reads(text: str, topic: str, fields: list[str]) -> None:
    path = parse_message_path(text)
    assert (path.topic, path.fields) == (topic, fields)


@pytest.mark.parametrize(("text", "column"), [
    ("zccm/p/x/@admin/event/progress", 10),  # @ only inside quotes
    ("/a..b", 4),
    ("/a.b[1", 5),  # a slice not closed leaves the [ unread
    ('"zccm/p', 1),
    ("", 1),
    ("/a.b{x==}", 5),
])
def test_paths_foxglove_refuses_name_the_column(text: str, column: int) -> None:
    with pytest.raises(MessagePathError, match=f"column {column}:"):
        parse_message_path(text)


@pytest.mark.parametrize(("layout", "plan"), SHIPPED.items())
def test_the_shipped_layouts_show_their_plans_topics_and_fields(layout: str, plan: str) -> None:
    loaded = load_layout(ROOT / "deployments" / layout)
    channels = plan_channels(load_plan(ROOT / "deployments" / plan))
    assert layout_problems(loaded, channels=channels) == []
    kinds = {panel.split("!")[0] for panel in loaded["configById"]}
    assert {"Log", "Plot", "3D", "RawMessages"} <= kinds
    assert any("experiment/distance.distance" in path["value"]
               for config in loaded["configById"].values() for path in config.get("paths", []))


def test_a_layout_names_the_field_a_type_lacks_and_a_panel_left_unconfigured() -> None:
    layout = {"configById": {"Plot!a": {"paths": [
        {"value": "zccm/thesis-h1/controller/command.u3"},
        {"value": "zccm/thesis-h1/controller/command.u1[0]"},
        {"value": "zccm/thesis-h1/nobody/command.u1"}]}},
        "layout": {"first": "Plot!a", "second": "Plot!b", "direction": "row"}}
    channels = plan_channels(load_plan(ROOT / "deployments" / "thesis_h1.yaml"))
    problems = layout_problems(layout, channels=channels, against="thesis_h1")
    assert len(problems) == 4, problems
    assert "no field 'u3' in VelocityCommand (fields: duration, sender" in problems[0]
    assert "u1 is not an array" in problems[1]
    assert "no topic 'zccm/thesis-h1/nobody/command' in thesis_h1" in problems[2]
    assert "names panel Plot!b, which configById does not configure" in problems[3]


def test_a_renamed_layout_shows_another_deployment_of_the_same_shape() -> None:
    loaded = load_layout(ROOT / "deployments" / "foxglove_h1.json")
    moved = renamed(loaded, "thesis-h1", "thesis-h1-arcos")
    arcos = plan_channels(load_plan(ROOT / "deployments" / "thesis_h1_arcos.yaml"))
    assert layout_problems(moved, channels=arcos) == []
    assert "thesis-h1/" not in json.dumps(moved).replace("thesis-h1-arcos/", "")


def test_the_layout_tool_exits_1_on_problems_and_2_on_a_file_that_is_no_layout(
        here: InProcess, tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"configById": {"RawMessages!x": {
        "topicPath": "zccm/thesis-h1/experiment/@admin/event/progress"}},
        "layout": "RawMessages!x"}))
    result = here.run("layout", "check", str(bad))
    assert result.returncode == 1 and "column 27: '@' cannot follow here" in result.stdout
    (tmp_path / "no.json").write_text("{\n  \"a\": [1,\n")
    result = here.run("layout", "check", str(tmp_path / "no.json"))
    assert result.returncode == 2 and "no.json:3:1: not JSON" in result.stderr
    assert "Traceback" not in result.stderr
