"""The recorder and the MCAP reader under fuzzing: whatever arrives or whatever a file holds,
a recording goes on and a file reads as far as it goes, with no exception but the tool's own.

Short in `make test` (ZCCM_FUZZ_EXAMPLES, default 150); `make fuzz` runs 20000.
"""

from __future__ import annotations

import io
import json
import os
import random
import struct
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from tests.conftest import wait_for
from zccm.data.mcapfile import RecordingError, recover, summarise
from zccm.data.recording import Recorder
from zccm.data.replay import Player
from zccm.data.ros2export import export
from zccm.deploy.domain import load_domain, open_session
from zccm.model.message import ENVELOPE
from zccm.wire.batch import batch_encoding, pack_batch

EXAMPLES = int(os.environ.get("ZCCM_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
TYPES = ["thesis.Pose2D", "thesis.SensorObservation", "vision.Image", "zccm.ClockTick",
         "numpy.f2py.__main__.X", "antigravity.X", "a.B", "", "x" * 300, "\x1b]0;hi\x07"]
ENCODINGS = ["application/json", "application/octet-stream", "zccm/batch", "text/plain", ""]
INT64 = [-1, 0, 1, 2**63 - 1, -(2**63), 2**62, 10**18]


def random_payload(rng: random.Random) -> bytes:
    choice = rng.randrange(6)
    if choice == 0:
        return rng.randbytes(rng.randrange(64))
    if choice == 1:
        depth = rng.choice([1, 10, 500, 5000, 50_000])
        return b"[" * depth + b"]" * depth
    if choice == 2:
        return json.dumps({"x": rng.random(), "y": rng.choice([1e308, -0.0, "a", None]),
                           "theta": rng.random(), "stamp": rng.random()}).encode()
    if choice == 3:
        return b'{"x": NaN, "y": Infinity, "theta": 1, "stamp": 1}'
    if choice == 4:
        return pack_batch([(rng.randbytes(8), ENVELOPE.pack(1, 1, n)) for n in range(3)])
    return rng.randbytes(rng.randrange(1, 4096))


def random_attachment(rng: random.Random) -> bytes | None:
    choice = rng.randrange(4)
    if choice == 0:
        return None
    if choice == 1:
        return rng.randbytes(rng.randrange(24))
    header = rng.choice([b"", b"{}", b"not json", b'{"width": 2, "height": 1}', b"[" * 5000])
    return ENVELOPE.pack(rng.choice(INT64), rng.choice(INT64),
                         rng.randrange(2**64)) + header


def test_a_live_recorder_takes_whatever_is_put(tmp_path: Path, domain_port: int,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    rng = random.Random(28)
    session = open_session(load_domain(None))
    recorder = Recorder(session, tmp_path / "fuzz.mcap", deployment="fz")
    recorder.start()
    sent = 0
    try:
        time.sleep(0.3)
        for n in range(EXAMPLES * 4):
            base = rng.choice(ENCODINGS)
            encoding = f"{base};{rng.choice(TYPES)}" if rng.random() < 0.8 else base
            if base == "zccm/batch":
                encoding = batch_encoding(f"application/json;{rng.choice(TYPES)}")
            session.put(f"zccm/fz/i{n % 7}/p{rng.randrange(5)}", random_payload(rng),
                        encoding=encoding, attachment=random_attachment(rng))
            sent += 1
        wait_for(lambda: recorder.stats.samples >= sent, timeout=30)
    finally:
        stats = recorder.stop()
        session.close()
    assert not stats.failure and stats.samples == sent
    found = summarise(tmp_path / "fuzz.mcap")
    assert found.complete and found.messages == stats.written + stats.derived
    assert "numpy.f2py.__main__" not in __import__("sys").modules


# -- damaged files ---------------------------------------------------------------------------
def small_recording(compression: CompressionType) -> bytes:
    stream = io.BytesIO()
    writer = Writer(stream, compression=compression, chunk_size=2048)
    writer.start()
    schema = writer.register_schema("thesis.Pose2D", "jsonschema", b'{"type": "object"}')
    channel = writer.register_channel("zccm/fz/robot/pose", "json", schema, {
        "zccm.encoding": "application/json;thesis.Pose2D", "zccm.type": "thesis.Pose2D",
        "zccm.kind": "shaped"})
    for n in range(60):
        writer.add_message(channel, n * 1000, json.dumps(
            {"x": n, "y": 0, "theta": 0, "stamp": n}).encode(), n * 1000, n)
    writer.finish()
    return stream.getvalue()


WHOLE = {c: small_recording(c) for c in (CompressionType.NONE, CompressionType.ZSTD,
                                         CompressionType.LZ4)}
RECORD = struct.Struct("<BQ")


def damaged(data: bytes, edits: list[tuple[int, int, int, bytes]]) -> bytes:
    """``data`` with each edit: (kind, where, value, bytes): flip, cut, insert a record, or
    overwrite a length with a huge one."""
    out = bytearray(data)
    for kind, where, value, extra in edits:
        at = where % max(len(out), 1)
        if kind == 0 and out:
            out[at] ^= 1 + value % 255
        elif kind == 1:
            del out[max(at, 1):]
        elif kind == 2:
            out[at:at] = RECORD.pack(value % 256, value * 7919 % 2**64) + extra
        elif at + 8 <= len(out):
            out[at:at + 8] = struct.pack("<Q", value * 2**32 % 2**64)
    return bytes(out)


edits = st.lists(st.tuples(st.integers(0, 3), st.integers(0, 10**6), st.integers(0, 2**40),
                           st.binary(max_size=40)), min_size=1, max_size=4)


@FUZZ
@given(st.sampled_from(list(WHOLE)), edits)
def test_a_damaged_file_reads_as_far_as_it_goes(tmp_path_factory: pytest.TempPathFactory,
                                                compression: CompressionType,
                                                changes: list[tuple[int, int, int, bytes]]
                                                ) -> None:
    folder = tmp_path_factory.mktemp("damaged")
    source = folder / "in.mcap"
    source.write_bytes(damaged(WHOLE[compression], changes))
    given_bytes = source.read_bytes()
    try:
        found = summarise(source)
    except RecordingError:
        return  # the magic itself is gone: said so
    written, _ = recover(source, folder / "out.mcap")
    with (folder / "out.mcap").open("rb") as stream:  # the copy is a finished file
        assert make_reader(stream).get_summary().statistics.message_count == written
    assert written == found.messages
    played = list(Player(None, source, rate=0.0).samples())
    assert len(played) <= found.messages
    export(source, folder / "ros2.mcap")
    assert source.read_bytes() == given_bytes  # nothing read is ever written
