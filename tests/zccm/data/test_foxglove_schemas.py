"""Every schema written to MCAP passes the rules of Foxglove's JSON Schema reader.

The rules, as Foxglove's parseJsonSchema applies them: every object has ``properties``, every
field has a ``type``; ``anyOf``, ``oneOf``, ``allOf``, ``$ref`` and arrays of arrays are not
taken.
"""

from __future__ import annotations

import json
from typing import Any

import jsonschema
import pytest

from zccm.data.recording import BLOB_SCHEMA, WRAPPED_SCHEMA
from zccm.model import foxglove
from zccm.model.message import message_type
from zccm.wire.protocol import known_message_types

TYPES = ("object", "array", "string", "number", "integer", "boolean")


def violations(schema: Any, where: str = "$") -> list[str]:
    found = []
    if not isinstance(schema, dict):
        return [f"{where}: not an object"]
    for keyword in ("anyOf", "oneOf", "allOf", "$ref"):
        if keyword in schema:
            found.append(f"{where}: {keyword}")
    kind = schema.get("type")
    if kind not in TYPES:
        found.append(f"{where}: type {kind!r}")
    if kind == "object":
        if "properties" not in schema:
            found.append(f"{where}: an object without properties")
        for name, field in schema.get("properties", {}).items():
            found += violations(field, f"{where}.{name}")
    if kind == "array":
        items = schema.get("items")
        if isinstance(items, dict) and items.get("type") == "array":
            found.append(f"{where}: an array of arrays")
        found += violations(items, f"{where}[]")
    return found


def shaped_schemas() -> dict[str, dict]:
    out = {name: foxglove.shaped(message_type(name).model_json_schema(mode="serialization"))
           for name in known_message_types()}
    out.update(foxglove.SCHEMAS)
    out.update({"(blob)": BLOB_SCHEMA, "(wrapped)": WRAPPED_SCHEMA})
    return out


@pytest.mark.parametrize("name", sorted(shaped_schemas()))
def test_every_schema_passes_foxglove_s_rules(name: str) -> None:
    assert violations(shaped_schemas()[name]) == []


def test_the_types_the_issue_named_are_among_them() -> None:
    names = known_message_types()
    for name in ("zccm.AdminEvent", "thesis.VelocityCommand", "thesis.ExplorationDataset",
                 "thesis.FitReport"):
        assert name in names
    event = shaped_schemas()["zccm.AdminEvent"]["properties"]
    assert event["state"]["type"] == "string"
    assert event["result"]["contentMediaType"] == "application/json"
    assert "deployment clock" in shaped_schemas()["thesis.Pose2D"]["properties"]["stamp"][
        "description"]


@pytest.mark.parametrize("name", ["zccm.AdminEvent", "thesis.ExplorationDataset",
                                  "thesis.VelocityCommand", "thesis.FitReport"])
def test_messages_go_to_the_file_and_back_unchanged(name: str) -> None:
    cls = message_type(name)
    example = {
        "zccm.AdminEvent": {"instance": "a", "node": "n", "kind": "state", "state": None,
                            "result": {"success": True, "final_distances": [0.1]}},
        "thesis.ExplorationDataset": {"observations": [[1.0, 2.0, 3.0]], "chained": [[0.0] * 3],
                                      "stages": [1], "virtual_rotation": 0.5,
                                      "drive_per_unit": 1.0, "jacobians": [[1.0, 0.0]]},
        "thesis.VelocityCommand": {"stamp": 1.5, "u1": 1.0, "u2": -0.5, "until": None},
        "thesis.FitReport": {"max_error": 0.1, "rms_error": 0.01, "kernels": 220, "sigma": 0.56,
                             "observations": 144, "kernel_centres": [[0.0, 0.5, 1.0]],
                             "time_axis": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]},
    }[name]
    message = cls.model_validate(example)
    payload, _ = message.encode()
    schema = foxglove.shaped(cls.model_json_schema(mode="serialization"))
    on_file = foxglove.to_file(json.loads(payload), schema)
    jsonschema.Draft202012Validator(schema).validate(on_file)  # the data fits the shape
    assert "null" not in json.dumps(on_file)
    back, _ = cls.model_validate(foxglove.from_file(on_file, schema)).encode()
    assert back == payload


def test_component_logs_are_published_as_foxglove_logs() -> None:
    import logging
    from types import SimpleNamespace

    from zccm.model.clock import WallClock
    from zccm.runtime.container import LogPublisher
    from zccm.wire.protocol import LogEvent

    puts: list[tuple[str, bytes]] = []
    session = SimpleNamespace(put=lambda key, payload, encoding: puts.append((key, payload)))
    container = SimpleNamespace(session=session, runtimes={"mapper": None}, clock=WallClock(),
                                part=SimpleNamespace(deployment="demo"))
    handler = LogPublisher(container)  # type: ignore[arg-type]
    logger = logging.getLogger("zccm.mapper")
    logger.addHandler(handler)
    try:
        logger.warning("fit error %.3f", 0.25)
        logging.getLogger("zccm.stranger").warning("not an instance of this container")
    finally:
        logger.removeHandler(handler)
    [(key, payload)] = puts
    assert key == "zccm/demo/mapper/@admin/event/log"
    event = LogEvent.decode(payload)
    assert (event.level, event.message, event.logger) == ("WARNING", "fit error 0.250",
                                                          "zccm.mapper")
    name, shape = event.to_foxglove()
    assert name == "foxglove.Log" and shape["level"] == 3
    jsonschema.Draft202012Validator(foxglove.SCHEMAS[name]).validate(shape)
    assert LogEvent.from_foxglove(shape) == event


def test_the_camera_model_is_where_the_pinhole_camera_projects_from() -> None:
    import numpy as np
    from scipy.spatial.transform import Rotation

    from zccm.components.sim_camera import camera_model
    from zccm.interfaces.vision import CameraModel
    from zccm.sim.camera import PinholeCamera

    camera = PinholeCamera(distortion=(0.0, 0.0), pan=0.2, tilt=0.5)
    model = camera_model(camera, 2.5)
    frame = Rotation.from_quat(model.orientation).as_matrix()  # camera axes in the world
    point = np.array([0.4, -0.3, 0.1])
    local = frame.T @ (point - np.array(model.position))
    pixel = (np.array(model.K).reshape(3, 3) @ local)[:2] / local[2]
    assert pixel == pytest.approx(camera.project(point)[0], abs=1e-6)
    name, shape = model.to_foxglove()
    assert name == "foxglove.CameraCalibration"
    jsonschema.Draft202012Validator(foxglove.SCHEMAS[name]).validate(shape)
    assert CameraModel.from_foxglove(json.loads(json.dumps(shape))) == model
    [(suffix, tf_name, tf)] = model.foxglove_extras()
    assert (suffix, tf_name, tf["child_frame_id"]) == ("tf", "foxglove.FrameTransform", "camera")
    jsonschema.Draft202012Validator(foxglove.SCHEMAS[tf_name]).validate(tf)


def test_the_detectors_discs_are_image_annotations() -> None:
    from zccm.interfaces.vision import BeaconDetection

    found = BeaconDetection(stamp=1.25, front=(100.0, 50.0), rear=(80.0, 60.0), radius=6.5,
                            confidence=0.9)
    name, shape = found.to_foxglove()
    assert name == "foxglove.ImageAnnotations" and len(shape["circles"]) == 2
    assert shape["circles"][0]["position"] == {"x": 100.0, "y": 50.0}
    jsonschema.Draft202012Validator(foxglove.SCHEMAS[name]).validate(shape)
    assert BeaconDetection.from_foxglove(json.loads(json.dumps(shape))) == found


def test_odometry_is_a_pose_in_frame_that_replays_exactly() -> None:
    from zccm.interfaces.thesis import OdometryEstimate

    estimate = OdometryEstimate(stamp=0.37, x=0.1, y=-0.2, theta=2.9,
                                covariance=[1e-6 * k for k in range(9)])
    name, shape = estimate.to_foxglove()
    assert name == "foxglove.PoseInFrame"
    jsonschema.Draft202012Validator(foxglove.SCHEMAS[name]).validate(shape)
    assert OdometryEstimate.from_foxglove(json.loads(json.dumps(shape))) == estimate


def test_each_robots_pose_has_a_frame_of_its_own() -> None:
    from zccm.interfaces.thesis import Pose2D

    frames = [Pose2D(stamp=1.0, x=0.5, y=0.0, theta=0.0, robot=robot).foxglove_extras()[0]
              for robot in ("robot0", "robot1", "")]
    assert [tf["child_frame_id"] for _, _, tf in frames] == [
        "robot0/base_link", "robot1/base_link", "base_link"]
    assert all(tf["parent_frame_id"] == "world" for _, _, tf in frames)
    jsonschema.Draft202012Validator(foxglove.SCHEMAS[frames[0][1]]).validate(frames[0][2])
