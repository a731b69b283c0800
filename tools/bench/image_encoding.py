"""Images on file: Foxglove's JSON shape (base64) against its protobuf one, same frames.

    python tools/bench/image_encoding.py [--frames N]

Rendered camera frames (1920x1080: JPEG at quality 90, and raw bgr8) are written to MCAP
both ways with each compression the recorder offers: as zccm writes them,
foxglove.CompressedImage / RawImage in JSON with the bytes in base64, and as the same schemas
in protobuf (foxglove-schemas-protobuf). Prints file size and the time to encode and write
per frame, and the ratios of JSON to protobuf measured in the same run. Needs
foxglove-schemas-protobuf, which the project itself does not (pip install it to run this).
"""

from __future__ import annotations

import argparse
import io
import json
import time

import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf import descriptor_pb2
from mcap.writer import CompressionType, Writer

from zccm.components.images import encode
from zccm.model import foxglove
from zccm.sim.camera import PinholeCamera
from zccm.sim.render import Renderer


def descriptor_set(message: type) -> bytes:
    files = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(file: object) -> None:
        if file.name in seen:  # type: ignore[attr-defined]
            return
        seen.add(file.name)  # type: ignore[attr-defined]
        for dependency in file.dependencies:  # type: ignore[attr-defined]
            add(dependency)
        proto = descriptor_pb2.FileDescriptorProto()
        file.CopyToProto(proto)  # type: ignore[attr-defined]
        files.file.append(proto)

    add(message.DESCRIPTOR.file)  # type: ignore[attr-defined]
    return files.SerializeToString()


def as_json(image: object) -> bytes:
    _, shape = image.to_foxglove()  # type: ignore[attr-defined]
    return json.dumps(shape).encode()


def as_protobuf(image: object) -> bytes:
    i = image  # type: ignore[assignment]
    if i.format == "jpeg":  # type: ignore[attr-defined]
        message = CompressedImage(frame_id=i.frame_id, data=i.data, format="jpeg")
    else:
        message = RawImage(frame_id=i.frame_id, width=i.width, height=i.height,
                           encoding="bgr8", step=i.width * 3, data=i.data)
    seconds = i.stamp  # type: ignore[attr-defined]
    message.timestamp.seconds, message.timestamp.nanos = int(seconds), int(seconds % 1 * 1e9)
    return message.SerializeToString()


def write(frames: list, encoding: str, compression: CompressionType) -> tuple[int, float]:
    """(bytes, s per frame) of writing ``frames`` in ``encoding``."""
    stream = io.BytesIO()
    writer = Writer(stream, compression=compression)
    writer.start()
    raw = frames[0].format == "bgr8"
    name = "foxglove.RawImage" if raw else "foxglove.CompressedImage"
    if encoding == "json":
        schema = writer.register_schema(name, "jsonschema",
                                        json.dumps(foxglove.SCHEMAS[name]).encode())
    else:
        schema = writer.register_schema(name, "protobuf",
                                        descriptor_set(RawImage if raw else CompressedImage))
    channel = writer.register_channel("camera/image", encoding, schema)
    convert = as_json if encoding == "json" else as_protobuf
    started = time.perf_counter()
    for k, frame in enumerate(frames):
        writer.add_message(channel, log_time=k, data=convert(frame), publish_time=k)
    writer.finish()
    return len(stream.getvalue()), (time.perf_counter() - started) / len(frames)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=30)
    args = parser.parse_args()
    renderer = Renderer(PinholeCamera(), seed=1)
    rendered = [renderer.render(np.array([-1.0 + 0.05 * k, 0.2, 0.1]))
                for k in range(args.frames)]
    for raw in (False, True):
        frames = [encode(f, k / 15, raw, 90) for k, f in enumerate(rendered)]
        kind = "raw bgr8" if raw else "JPEG q90"
        for compression in (CompressionType.NONE, CompressionType.LZ4, CompressionType.ZSTD):
            size_j, time_j = write(frames, "json", compression)
            size_p, time_p = write(frames, "protobuf", compression)
            print(f"{kind:9} {compression.name.lower():5}: JSON {size_j / len(frames) / 1e6:6.2f}"
                  f" MB/frame {time_j * 1e3:6.1f} ms | protobuf"
                  f" {size_p / len(frames) / 1e6:6.2f} MB/frame {time_p * 1e3:6.1f} ms |"
                  f" JSON/protobuf size {size_j / size_p:.2f}, time {time_j / time_p:.2f}")


if __name__ == "__main__":
    main()
