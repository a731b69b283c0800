"""BeaconDetector: camera frames in, sensor observations s = (u, v, heading) out.

The observation carries the frame's capture stamp, not the time of detection, so the method
can evaluate it at the instant of sensing. A frame without a confident detection, or one that
does not decode, publishes nothing and is counted; the counts go to ``<name>.json`` in the
results folder. The heading is unwrapped around the first one seen, so the observations of a
run stay on one branch of the angle.
"""

from __future__ import annotations

import json

from pydantic import Field

from zccm import Component, EventSink, EventSource
from zccm.algorithms.beacon import BeaconFinder, DetectorConfig
from zccm.interfaces.thesis import SensorObservation
from zccm.interfaces.vision import BeaconDetection, Image
from zccm.sim.kinematics import wrap_angle

from .images import decode, to_full_size


class BeaconDetector(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        # wider JPEGs decode at 1/2, 1/4 or 1/8 of their size
        max_decode_width: int = Field(2560, gt=0)
        min_confidence: float = DetectorConfig.min_confidence

    image = EventSink(Image)
    observation = EventSource(SensorObservation)
    annotations = EventSource(BeaconDetection)  # the discs found, over the frame in Foxglove

    def configure(self) -> None:
        self.finder = BeaconFinder(DetectorConfig(min_confidence=self.attributes.min_confidence))
        self.counts = {"frames": 0, "detections": 0, "no_detection": 0, "undecodable": 0}
        self.reference: float | None = None

    def on_image(self, image: Image) -> None:
        self.counts["frames"] += 1
        frame, scale = decode(image, self.attributes.max_decode_width)
        if frame is None:
            self.counts["undecodable"] += 1
            self.log.warning("frame at %.3f: %d bytes of %s do not decode", image.stamp,
                             len(image.data), image.format)
            return
        found = self.finder.detect(frame)
        if found is None:
            self.counts["no_detection"] += 1
            return
        self.counts["detections"] += 1
        u, v = to_full_size((found.front + found.rear) / 2, scale)
        heading = float(found.observation[2])
        if self.reference is None:
            self.reference = heading
        heading = self.reference + wrap_angle(heading - self.reference)
        self.observation.push(SensorObservation(stamp=image.stamp, s=[float(u), float(v), heading],
                                                confidence=found.confidence, source="camera"))
        front, rear = (to_full_size(p, scale) for p in (found.front, found.rear))
        self.annotations.push(BeaconDetection(
            stamp=image.stamp, frame_id=image.frame_id, front=(float(front[0]), float(front[1])),
            rear=(float(rear[0]), float(rear[1])), radius=found.radius * scale,
            confidence=found.confidence))

    def passivate(self) -> None:
        (self.out_dir / f"{self.name}.json").write_text(json.dumps(self.counts))
        self.log.info("%d frames: %d detections, %d without, %d undecodable",
                      self.counts["frames"], self.counts["detections"],
                      self.counts["no_detection"], self.counts["undecodable"])
