"""A connection's effects (drop, offset, quantize, delay, sample): as a plain channel on a
clock of the test's own, as the plan checks them, and through a launch in simulated time."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.conftest import PLANS, Processes, read_launch
from zccm.deploy.entries import LinkEffects
from zccm.deploy.plan import load_plan
from zccm.errors import PlanError
from zccm.interfaces.thesis import Pose2D
from zccm.runtime.counters import Counters
from zccm.runtime.link_effects import Channel


class Clock:
    """A clock the test moves, running what was scheduled when its time comes."""

    def __init__(self) -> None:
        self.t = 0.0
        self.due: list[tuple[float, Callable[[], None]]] = []

    def later(self, at: float, fn: Callable[[], None]) -> None:
        self.due.append((at, fn))

    def advance(self, to: float) -> None:
        while (ready := sorted((d for d in self.due if d[0] <= to), key=lambda d: d[0])):
            at, fn = ready[0]
            self.due.remove(ready[0])
            self.t = at
            fn()
        self.t = to


def _channel(clock: Clock, **effects: object) -> tuple[Channel, list[Pose2D], Counters]:
    counters, heard = Counters(), []
    channel = Channel(LinkEffects.model_validate(effects), Pose2D, "robot.pose",
                      lambda: clock.t, clock.later, counters)
    return channel, heard, counters


def _pose(t: float, x: float = 0.123) -> Pose2D:
    return Pose2D(stamp=t, x=x, y=-0.456, theta=0.5, robot="r")


def test_quantize_and_offset_act_on_the_numbers_and_leave_the_stamp() -> None:
    clock = Clock()
    channel, heard, _ = _channel(clock, quantize=0.1, offset={"x": 1.0})
    channel.take(_pose(0.333), heard.append)
    [pose] = heard
    assert (pose.stamp, pose.x, pose.y, pose.theta) == (0.333, pytest.approx(1.1),
                                                        pytest.approx(-0.5), pytest.approx(0.5))
    named, heard2, _ = _channel(clock, quantize={"step": 0.1, "fields": ["y"]})
    named.take(_pose(0.0), heard2.append)
    assert heard2[0].x == 0.123 and heard2[0].y == pytest.approx(-0.5)


def test_a_seeded_drop_takes_the_same_messages_each_run_and_counts_them() -> None:
    runs = []
    for _ in range(2):
        clock = Clock()
        channel, heard, counters = _channel(clock, drop=0.3, seed=4)
        for k in range(1000):
            channel.take(_pose(k * 0.01, x=float(k)), heard.append)
        runs.append([p.x for p in heard])
        assert counters.link_dropped == 1000 - len(heard)
    assert runs[0] == runs[1] and 620 < len(runs[0]) < 780


def test_a_delayed_sampled_link_gives_the_newest_message_at_each_instant() -> None:
    clock = Clock()
    channel, heard, _ = _channel(clock, delay=0.25, sample=0.5)
    times: list[float] = []
    for k in range(20):  # 10 Hz for 2 s
        clock.advance(k * 0.1)
        channel.take(_pose(clock.t, x=float(k)), lambda p: (heard.append(p),
                                                            times.append(clock.t)))
    clock.advance(5.0)
    assert times == pytest.approx([0.5, 1.0, 1.5, 2.0, 2.5])
    # held 0.25 s, so at t = 1.0 the newest arrived is the message sent at 0.7
    assert [p.x for p in heard] == [2.0, 7.0, 12.0, 17.0, 19.0]


def test_the_plan_refuses_effects_that_cannot_act_naming_the_line(tmp_path: Path) -> None:
    text = (PLANS / "effects.yaml").read_text()
    for wrong, said in (("offset: {n: 1000}", "offset: {text: 1}"),
                        ("drop: 0.5, seed: 7", "drop: 1.5"),
                        ("drop: 0.5, seed: 7", "quantize: 0.1"),
                        ("sample: 0.5", "sample: -1")):
        (tmp_path / "plan.yaml").write_text(text.replace(wrong, said))
        (tmp_path / "demo_components.py").write_text(
            (PLANS / "demo_components.py").read_text())
        with pytest.raises(PlanError) as caught:
            load_plan(tmp_path / "plan.yaml")
        [problem] = caught.value.problems
        assert "plan.yaml:1" in problem, problem
        assert {"offset: {text: 1}": "text: no numeric field of demo_components.Count (its"
                " numeric fields: n)", "drop: 1.5": "less than 1",
                "quantize: 0.1": "demo_components.Count has no float field to round",
                "sample: -1": "greater than 0"}[said] in problem


def test_the_graph_says_what_each_connection_does() -> None:
    from zccm.cli.graph import to_dot

    dot = to_dot(load_plan(PLANS / "effects.yaml"))
    assert "count -> count [sample 0.5 s, delay 0.25 s, offset n +1000]" in dot
    assert "count -> count [drop 0.5]" in dot


def test_in_simulated_time_a_link_holds_offsets_samples_and_loses(procs: Processes,
                                                                  tmp_path: Path) -> None:
    result = procs.run("launch", str(PLANS / "effects.yaml"), "--out", str(tmp_path),
                       timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    sampled = json.loads((tmp_path / "sampled.json").read_text())
    at = json.loads((tmp_path / "sampled.at.json").read_text())
    assert sampled and all(n > 1000 for n in sampled)
    assert all(abs(t / 0.5 - round(t / 0.5)) < 1e-6 for t in at), at  # on the instants
    assert len(sampled) <= len(json.loads((tmp_path / "lossy.json").read_text())) + 10
    lossy = read_launch(tmp_path)["instances"]["lossy"]["counters"]
    assert lossy["link_dropped"] > 5 and lossy["received"] > lossy["link_dropped"] / 3
