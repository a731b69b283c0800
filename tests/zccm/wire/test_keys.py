"""The key scheme: every key a builder makes, its reader takes apart again, and the control
plane's keys never match the data's wildcards."""

from __future__ import annotations

import zenoh

from zccm.wire import keys


def matches(pattern: str, key: str) -> bool:
    return zenoh.KeyExpr(pattern).intersects(zenoh.KeyExpr(key))


def test_data_keys_round_trip() -> None:
    key = keys.data("demo", "camera", "image")
    assert key == "zccm/demo/camera/image"
    assert keys.split_data_key(key) == ("demo", "camera", "image")
    assert keys.port_of(key) == "image" and keys.deployment_of(key) == "demo"
    assert keys.within_deployment(key) == "camera/image"
    assert keys.without_root(key) == "demo/camera/image"
    assert matches(keys.outputs("demo", "camera"), key)
    assert matches(keys.deployment_data("demo"), key)


def test_control_keys_are_not_data() -> None:
    for key in (keys.admin("demo", "camera", "state"), keys.alive("demo", "n", "camera"),
                keys.clock("demo"), keys.container_alive("demo", "n", "42"),
                keys.launch_claim("demo", "n", "c"), keys.plan_graph("demo")):
        assert keys.split_data_key(key) is None, key
        assert not matches(keys.deployment_data("demo"), key), key
        assert not matches(keys.outputs("demo", "camera"), key), key


def test_control_keys_round_trip() -> None:
    assert keys.parse_alive(keys.alive("demo", "robot", "pioneer")) == ("demo", "robot",
                                                                         "pioneer")
    assert keys.is_liveliness(keys.alive("demo", "robot", "pioneer"))
    assert keys.admin_op(keys.admin("demo", "pioneer", "info")) == ("pioneer", "info")
    assert matches(keys.admin_events("demo"), keys.admin_events("demo", "pioneer", "state"))
    assert keys.parse_launch_claim(keys.launch_claim("demo", "robot", "0042_ab")) == (
        "robot", "0042_ab")
    assert keys.parse_container_alive(keys.container_alive("demo", "robot", "42")) == (
        "robot", "42")
    assert keys.follower_of(keys.clock_reached("demo", "robot/42")) == "robot/42"
    assert keys.node_of_manager(keys.node_manager("robot", "start")) == "robot"
    assert keys.node_of_manager(keys.node_alive("robot")) == "robot"
    assert matches(keys.alive_pattern("demo"), keys.alive("demo", "robot", "pioneer"))
    assert matches(keys.launch_claims("demo"), keys.launch_claim("demo", "robot", "c"))


def test_names_and_targets() -> None:
    assert keys.is_valid_name("camera_2") and keys.is_valid_name("robot-laptop")
    assert not any(keys.is_valid_name(bad) for bad in ("", "a/b", "a*", "$x", "1st", "a b"))
    assert keys.is_concrete("zccm/demo/camera/image")
    assert not keys.is_concrete("zccm/demo/*/image")
    assert keys.is_key_expression("zccm/demo/camera/image")
    assert not keys.is_key_expression("camera.image")
