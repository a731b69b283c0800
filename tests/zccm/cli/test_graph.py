"""`zccm graph` drawn without graphviz: the columns follow the data, every instance is in the
picture, and each format is the one asked for."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import PLANS, ROOT
from zccm.cli.graph import draw, positions, ranks
from zccm.deploy.plan import load_plan


def test_columns_follow_the_event_connections_with_cycles_set_aside() -> None:
    rank = ranks(load_plan(ROOT / "deployments" / "thesis_h1.yaml"))
    # the robot feeds the sensor, which feeds the controller; the commands back close cycles
    assert rank["pioneer"] == 0
    assert rank["pioneer"] < rank["sensor"] < rank["controller"] < rank["experiment"]
    assert rank["explorer"] < rank["mapper"] < rank["experiment"]


def test_each_node_has_its_band_and_no_two_boxes_share_a_place() -> None:
    plan = load_plan(ROOT / "deployments" / "thesis_camera.yaml")
    centre, bands = positions(plan)
    assert set(centre) == set(plan.instances) and set(bands) == set(plan.nodes)
    assert len(set(centre.values())) == len(centre)
    for node, (top, bottom) in bands.items():
        assert all(bottom < centre[name][1] < top for name in plan.instances_on(node))


@pytest.mark.parametrize("suffix", ["png", "svg", "pdf"])
def test_the_drawing_is_written_in_the_format_asked(tmp_path: Path, suffix: str) -> None:
    output = tmp_path / f"g.{suffix}"
    draw(load_plan(PLANS / "two_nodes.yaml"), output, suffix)
    head = output.read_bytes()[:200]
    assert {"png": head.startswith(b"\x89PNG"), "pdf": head.startswith(b"%PDF"),
            "svg": b"<svg" in output.read_bytes()}[suffix]
    if suffix == "svg":
        text = output.read_text()
        assert all(name in text for name in ("talker", "listener", "caller", "calculator"))
