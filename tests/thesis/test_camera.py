"""The camera path as plain code: rendering, detection, decoding, bridging a late observation."""

from __future__ import annotations

import numpy as np
import pytest

from zccm.algorithms.beacon import BeaconFinder
from zccm.algorithms.time_axis import advance_along, chained_step
from zccm.components.detector import BeaconDetector as DetectorComponent
from zccm.components.images import decode, encode, reduction, to_full_size
from zccm.interfaces.vision import Image
from zccm.sim.camera import PinholeCamera
from zccm.sim.render import Renderer, beacon_view

CAMERA = PinholeCamera()


def path_poses(count: int = 30) -> list[np.ndarray]:
    return [np.array([-2.0 + 0.08 * k, 0.5 - 0.03 * k, 0.8 - 0.04 * k]) for k in range(count)]


def test_the_camera_sees_the_explored_region() -> None:
    for corner in ([-2.5, -2.3, 0.0], [2.5, -2.3, 0.0], [-2.5, 2.3, 0.0], [2.5, 2.3, 0.0]):
        u, v, _ = beacon_view(CAMERA, np.array(corner)).observation
        assert 0 < u < CAMERA.width and 0 < v < CAMERA.height


def test_detections_match_the_rendered_projection_to_half_a_pixel() -> None:
    renderer = Renderer(CAMERA, seed=2)
    detector = BeaconFinder()
    errors = []
    for pose in path_poses():
        frame, scale = decode(encode(renderer.render(pose), 0.0))
        found = detector.detect(frame)
        assert found is not None and found.confidence >= 0.5
        truth = beacon_view(CAMERA, pose)
        errors += [np.linalg.norm(to_full_size(found.front, scale) - truth.front),
                   np.linalg.norm(to_full_size(found.rear, scale) - truth.rear)]
    assert np.median(errors) < 0.5
    heading = found.observation[2]
    assert heading == pytest.approx(truth.observation[2], abs=0.02)


def test_a_5k_frame_decodes_at_half_size_and_still_lands_within_half_a_pixel() -> None:
    camera = PinholeCamera(width=5120, height=2880)
    pose = np.array([0.5, 0.3, 0.2])
    image = encode(Renderer(camera, noise=1.0).render(pose), 0.0)
    frame, scale = decode(image, max_width=2560)
    assert scale == 2 and frame.shape == (1440, 2560, 3)
    found = BeaconFinder().detect(frame)
    truth = beacon_view(camera, pose)
    assert np.linalg.norm(to_full_size(found.front, scale) - truth.front) < 0.5
    assert reduction(640, 2560) == 1 and reduction(20000, 2560) == 8


def test_no_beacon_no_detection() -> None:
    empty = Renderer(CAMERA).render(np.array([30.0, 0.0, 0.0]))  # far outside the view
    assert BeaconFinder().detect(empty) is None
    assert BeaconFinder().detect(np.zeros((480, 640, 3), np.uint8)) is None
    assert BeaconFinder().detect(np.zeros((0, 0, 3), np.uint8)) is None


def test_garbage_bytes_are_counted_never_raised() -> None:
    detector = DetectorComponent()
    detector.configure()
    frames = [Image(stamp=0.0, format="jpeg", width=1920, height=1080, data=b"not a jpeg"),
              Image(stamp=0.1, format="jpeg", width=1920, height=1080, data=b""),
              Image(stamp=0.2, format="bgr8", width=4, height=4, data=b"\x00" * 7),
              encode(Renderer(CAMERA).render(np.array([0.0, 0.0, 0.0])), 0.3)]
    for frame in frames:
        detector.on_image(frame)
    assert detector.counts == {"frames": 4, "detections": 1, "no_detection": 0,
                               "undecodable": 3}
    [observation] = detector.context.outputs["observation"]
    assert observation.stamp == 0.3 and observation.source == "camera"


def test_the_heading_stays_on_one_branch() -> None:
    detector = DetectorComponent()
    detector.configure()
    renderer = Renderer(CAMERA, noise=0.0, lighting=0.0)
    for theta in np.linspace(2.0, 2.0 + 2 * np.pi, 25):  # one full turn from near 90 degrees
        detector.on_image(encode(renderer.render(np.array([0.0, 0.0, theta])), theta))
    headings = np.array([o.s[2] for o in detector.context.outputs["observation"]])
    reference = headings[0]
    assert reference > 1.5  # so the image's raw angles, in (-pi, pi], would leave the branch
    assert headings.max() > np.pi and np.all(np.abs(headings - reference) <= np.pi + 1e-9)


def test_a_late_observation_is_carried_along_the_robots_motion() -> None:
    z0 = np.array([-1.0, 0.2, 0.3])
    poses = [np.array([0.0, 0.0, 0.0])]
    for _ in range(20):  # 0.2 s of driving at 1 m/s while turning at 0.5 rad/s
        x, y, theta = poses[-1]
        poses.append(np.array([x + 0.01 * np.cos(theta + 0.0025), y + 0.01 * np.sin(
            theta + 0.0025), theta + 0.005]))
    expected = z0.copy()
    for _ in range(20):
        expected = chained_step(expected, 1.0, 0.5, 0.01)
    carried = advance_along(z0, np.array(poses), np.eye(2))
    assert np.allclose(carried, expected, atol=1e-6)


def test_panning_moves_the_view_while_the_camera_runs() -> None:
    from zccm.components.sim_camera import SimCamera

    camera = SimCamera({"width": 640, "height": 360, "noise": 0.0})
    camera.configure()
    camera.attributes = camera.attributes.model_copy(update={"pan": 0.2})
    camera.attributes_changed({"pan"})
    assert camera.repoint.is_set()  # the capture loop points the renderer anew before a frame
    pose = np.array([0.0, 0.0, 0.0])
    before = BeaconFinder().detect(camera.renderer.render(pose)).observation
    camera.renderer.point(camera._camera())
    after = BeaconFinder().detect(camera.renderer.render(pose)).observation
    assert after[0] - before[0] < -50  # panned right: the robot moves left in the image


def test_an_image_survives_its_foxglove_shape_exactly() -> None:
    image = encode(Renderer(PinholeCamera(width=640, height=360)).render(np.zeros(3)), 1 / 15)
    name, shape = image.to_foxglove()
    assert name == "foxglove.CompressedImage"
    assert Image.from_foxglove(shape) == image  # stamp to the bit, size read from the JPEG
    raw = encode(np.zeros((4, 6, 3), np.uint8), 0.1, raw=True)
    name, shape = raw.to_foxglove()
    assert name == "foxglove.RawImage" and Image.from_foxglove(shape) == raw
