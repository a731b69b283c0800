"""The fleet's components, detached: the world and the range sensor show a robot the rest,
not itself; the controllers drive from what they are told. The plans run through a launch
in tests/zccm/launch/test_multihost.py (a host per robot) and tools/fleet_experiments.py."""

from __future__ import annotations

import pytest

from zccm.components.formation_controller import FormationController
from zccm.components.potential_field_controller import PotentialFieldController
from zccm.components.range_sensor import RangeSensor
from zccm.components.virtual_structure_controller import VirtualStructureController, offsets
from zccm.components.world import World
from zccm.interfaces.fleet import Detections, FormationError, Scene
from zccm.interfaces.thesis import Pose2D


def test_the_world_shows_every_named_robot_and_refuses_a_pose_of_nobody() -> None:
    world = World({"boxes": [[4, -1, 0.6]], "robot_radius": 0.5})
    world.configure()
    world.on_pose(Pose2D(stamp=1.0, x=1.0, y=2.0, theta=0.0, robot="robot1"))
    world.on_pose(Pose2D(stamp=1.0, x=0.0, y=0.0, theta=0.0))
    world.publish()
    [scene] = world.context.outputs["scene"]
    assert scene.robots == {"robot1": (1.0, 2.0, 0.0)} and scene.boxes == [(4, -1, 0.6)]
    assert [port for port, _ in world.context.rejected] == ["pose"]


def test_the_range_sensor_sees_within_its_range_and_never_its_own_robot() -> None:
    sensor = RangeSensor({"range": 3.0})
    sensor.configure()
    sensor.on_scene(Scene(stamp=0.0, boxes=[(2.0, 0.0, 0.6), (9.0, 0.0, 0.6)],
                          robots={"me": (0.0, 0.0, 0.0), "other": (0.0, 1.5, 0.0)},
                          robot_radius=0.5))
    sensor.on_pose(Pose2D(stamp=0.5, x=0.0, y=0.0, theta=0.0, robot="me"))
    [seen] = sensor.context.outputs["detections"]
    assert sorted(seen.points) == [(0.0, 1.0), (1.7, 0.0)]  # the near box and the other's disc


def test_the_navigator_drives_to_its_goal_and_away_from_what_it_senses() -> None:
    controller = PotentialFieldController({"goal": [10, 0]})
    controller.configure()
    controller.on_detections(Detections(stamp=0.0, robot="r", pose=(0.0, 0.0, 0.0),
                                        points=[], range=3.0))
    controller.on_detections(Detections(stamp=0.1, robot="r", pose=(0.0, 0.0, 0.0),
                                        points=[(0.5, 0.0)], range=3.0))
    free, blocked = controller.context.outputs["command"]
    assert free.u1 == pytest.approx(10.0) and free.u2 == 0.0  # xi (goal - q), heading 0
    assert blocked.u1 < free.u1  # the obstacle ahead holds it back


def test_a_follower_waits_for_the_robot_it_follows() -> None:
    follower = FormationController({"offset": [-0.2, 0.0]})
    follower.configure()
    seen = Detections(stamp=0.0, robot="r1", pose=(0.0, 0.0, 0.0), points=[], range=0.3)
    follower.on_detections(seen)
    assert not follower.context.outputs.get("command")
    follower.on_reference(Pose2D(stamp=0.0, x=1.0, y=0.0, theta=0.0, robot="r0"))
    follower.on_detections(seen)
    [command] = follower.context.outputs["command"]
    assert command.u1 > 0  # toward its slot at (0.8, 0)


def test_a_structure_robot_reports_its_error_and_couples_only_when_connected() -> None:
    assert offsets("line", 3, 0.3) == [(0.0, -0.3), (0.0, 0.0), (0.0, 0.3)]
    with pytest.raises(ValueError, match="shape triangle is three robots"):
        offsets("triangle", 4, 0.3)
    commands = {}
    for graph in ("connected", "disconnected"):
        robot = VirtualStructureController({"index": 1, "graph": graph})
        robot.configure()
        robot.on_neighbour(FormationError(stamp=0.0, index=0, error=(0.0, 0.3, 0.0),
                                          desired=(0.0, 0.0, 0.0)))
        robot.on_pose(Pose2D(stamp=1.0, x=-1.0, y=-0.8, theta=0.0, robot="robot1"))
        [error] = robot.context.outputs["error"]
        assert error.index == 1 and len(error.error) == 3
        commands[graph] = robot.context.outputs["command"][0].u2
    assert commands["connected"] != commands["disconnected"]

