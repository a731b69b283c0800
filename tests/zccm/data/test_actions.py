"""What a Foxglove client's message turns into, without a server or a domain."""

from __future__ import annotations

import json

import pytest

from zccm.data.actions import ActionRefused, message_for, split_parameter, target

SINKS = {"zccm/thesis-camera/pioneer/command": "thesis.VelocityCommand",
         "zccm/thesis-camera/odometry/ticks": "thesis.WheelTicks"}


def test_teleop_drives_the_one_robot_command_sink_with_a_held_command() -> None:
    key, type_name = target("/cmd_vel", SINKS, "thesis-camera")
    assert (key, type_name) == ("zccm/thesis-camera/pioneer/command", "thesis.VelocityCommand")
    twist = {"linear": {"x": 0.3, "y": 0.0, "z": 0.0}, "angular": {"x": 0, "y": 0, "z": -0.5}}
    command = json.loads(message_for(twist, type_name))
    assert command == {"stamp": 0.0, "u1": 0.3, "u2": -0.5, "duration": 0.0, "seq": 0,
                       "sender": "foxglove"}  # held until the next: the watchdog's to stop
    two = {**SINKS, "zccm/thesis-camera/other/command": "thesis.VelocityCommand"}
    with pytest.raises(ActionRefused, match=r"there are 2 .*: set Teleop's topic to one"):
        target("/cmd_vel", two, "thesis-camera")


def test_what_is_no_sink_or_not_its_type_is_refused_with_the_reason() -> None:
    with pytest.raises(ActionRefused, match=r"zccm/x/y/z is no sink of a live instance: "
                                            r"publish on one of zccm/thesis-camera/"):
        target("zccm/x/y/z", SINKS, "*")
    with pytest.raises(ActionRefused, match=r"not a valid thesis\.VelocityCommand: u1: Input "
                                            r"should be a valid number"):
        message_for({"stamp": 0.0, "u1": "fast", "u2": 0.0}, "thesis.VelocityCommand")
    with pytest.raises(ActionRefused, match=r"not a valid thesis\.VelocityCommand: u1"):
        message_for({"stamp": 0.0, "u1": float("nan"), "u2": 0.0}, "thesis.VelocityCommand")


def test_parameter_names_are_instance_dot_attribute() -> None:
    assert split_parameter("pioneer.watchdog") == ("*", "pioneer", "watchdog")
    assert split_parameter("thesis-h1/sensor.noise") == ("thesis-h1", "sensor", "noise")
    with pytest.raises(ActionRefused, match=r"names are INSTANCE\.ATTRIBUTE"):
        split_parameter("watchdog")
