"""Recording to MCAP and replaying: schemas, crash safety, replay into live components."""

from __future__ import annotations

import importlib
import json
import signal
import threading
import time
from pathlib import Path

import cv2
import jsonschema
import numpy as np
from mcap.reader import make_reader

from tests.conftest import PLANS, ROOT, InProcess, Processes, wait_for
from tests.zccm.data.rosbags_check import converted_count, read_rosbag2
from zccm.data.mcapfile import summarise as contents
from zccm.data.replay import Player
from zccm.deploy.domain import load_domain, open_session
from zccm.sim.camera import PinholeCamera
from zccm.sim.render import Renderer

from .test_foxglove_schemas import violations


def video_plan(tmp_path: Path, frames: int = 30) -> Path:
    renderer = Renderer(PinholeCamera(width=640, height=360), seed=4)
    video = tmp_path / "beacon.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (640, 360))
    for k in range(frames):
        writer.write(renderer.render(np.array([-1.0 + 0.05 * k, 0.2, 0.1])))
    writer.release()
    plan = tmp_path / "video.yaml"
    text = (PLANS / "video.yaml.in").read_text().replace("@VIDEO@", str(video))
    plan.write_text(text.replace("realtime: false", "realtime: true"))
    return plan


def messages(path: Path) -> list[tuple[str, str, bytes, object]]:
    with path.open("rb") as stream:
        return [(channel.topic, schema.name, message.data, message)
                for schema, channel, message in make_reader(stream).iter_messages()]


def test_every_recorded_message_matches_its_channels_schema(here: InProcess, procs: Processes,
                                                            tmp_path: Path) -> None:
    plan = video_plan(tmp_path)
    recording = tmp_path / "run.mcap"
    result = procs.run("launch", str(plan), "--out", str(tmp_path / "out"), "--duration", "30",
                       "--record", str(recording), cwd=PLANS)
    assert result.returncode == 0, result.stderr[-3000:]
    with recording.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        schemas = {s.id: s for s in summary.schemas.values()}
        validators = {i: jsonschema.Draft202012Validator(json.loads(s.data))
                      for i, s in schemas.items()}
        assert all(s.encoding == "jsonschema" for s in schemas.values())
        for schema in schemas.values():  # as Foxglove's reader takes them
            assert violations(json.loads(schema.data)) == [], schema.name
        seen: dict[str, int] = {}
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json"
            validators[schema.id].validate(json.loads(message.data))
            seen[schema.name] = seen.get(schema.name, 0) + 1
            assert message.log_time >= message.publish_time > 0
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert seen["foxglove.CompressedImage"] == 30, result.stderr[-3000:]  # what went missing
    assert "never reached the recorder" not in result.stderr, result.stderr[-3000:]
    assert seen["thesis.SensorObservation"] == 30
    assert seen["foxglove.ImageAnnotations"] == 30  # the detector's discs over each frame
    assert seen["zccm.AdminEvent"] > 0
    assert metadata["zccm"]["plan_path"] == str(plan.resolve())
    images = [m for t, _, _, m in messages(recording) if t.endswith("camera/image")]
    assert [m.sequence for m in images] == list(range(1, 31))  # the sender's sequence numbers

    # the same run for ROS 2 tools: every message read back by rosbags, and converted
    bag = tmp_path / "video_bag"
    exported = here.run("mcap", "export", "--rosbag2", str(recording), str(bag))
    assert exported.returncode == 0, exported.stderr
    counts, kept = read_rosbag2(bag)
    assert counts["/video/camera/image"] == 30
    assert counts["/video/detector/annotations"] == 3 * 30  # two discs and a line a frame
    front, rear, line = kept["/video/detector/annotations"]
    assert (front.type, rear.type, line.type, len(line.points)) == (0, 0, 1, 2)
    assert front.__msgtype__ == "visualization_msgs/msg/ImageMarker"
    assert {log.name for log in kept["/rosout"]} >= {"zccm.camera"}  # components' logs
    assert converted_count(bag, tmp_path / "video.bag") == sum(counts.values())
    info = here.run("info", str(recording))
    assert "foxglove.CompressedImage" in info.stdout and "complete" in info.stdout
    assert "compression zstd" in info.stdout and "MB" in info.stdout
    assert "[zccm.plan]" not in info.stdout and "--plan shows it" in info.stdout
    assert "[zccm.plan]" in here.run("info", str(recording), "--plan").stdout
    summary = json.loads(here.run("info", str(recording), "--json").stdout)
    assert summary["complete"] and summary["compression"] == "zstd"
    assert {c["topic"]: c["count"] for c in summary["channels"]}[
        next(c["topic"] for c in summary["channels"] if c["topic"].endswith("camera/image"))] == 30


def test_a_killed_recorder_loses_at_most_a_second(here: InProcess, procs: Processes, tmp_path: Path,
                                                 domain_port: int, monkeypatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    recording = tmp_path / "killed.mcap"
    partial = tmp_path / "killed.mcap.partial"  # what the file is called until it ends
    recorder = procs.start("record", "-o", str(recording), "--deployment", "talk")
    session = open_session(load_domain(None))
    sent: list[int] = []
    try:
        wait_for(lambda: partial.exists())
        wait_for(lambda: list(session.info.peers_zid()))
        time.sleep(1.0)  # the recorder's subscription reaches this session
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:  # 200 messages a second, each stamped when sent
            sent.append(time.time_ns())
            session.put("zccm/talk/talker/count", json.dumps({"n": len(sent)}),
                        encoding="application/json;demo_components.Count")
            time.sleep(0.005)
        killed_at = time.time_ns()
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(10)
    finally:
        session.close()
    assert not recording.exists()
    found = contents(partial)
    assert not found.complete and found.messages > 100
    kept = [stamp for stamp in sent if stamp <= found.end_ns]
    assert (killed_at - kept[-1]) / 1e9 < 1.0  # lost: at most the last second before the kill
    info = here.run("info", str(partial))
    assert info.returncode == 0 and "unfinished" in info.stdout
    assert "zccm mcap recover" in info.stderr and "Traceback" not in info.stderr
    again = procs.run("record", "-o", str(recording), "--duration", "1")  # the cut file stays
    assert again.returncode == 2 and "killed.mcap.partial exists" in again.stderr
    result = here.run("mcap", "recover", str(partial), str(recording))
    assert result.returncode == 0, result.stderr
    with recording.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary.statistics.message_count == found.messages
    assert contents(recording).complete


def test_replay_publishes_in_order_and_skips_what_does_not_decode(tmp_path: Path,
                                                                  domain_port: int,
                                                                  monkeypatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    source = tmp_path / "talk.mcap"
    from mcap.writer import Writer

    with source.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        count = writer.register_schema("demo_components.Count", "jsonschema", b"{}")
        good = writer.register_channel("zccm/talk/talker/count", "json", count,
                                       {"zccm.encoding": "application/json;demo_components.Count",
                                        "zccm.type": "demo_components.Count",
                                        "zccm.kind": "json"})
        odd = writer.register_channel("zccm/talk/talker/odd", "cbor", count, {})
        base = time.time_ns()
        for n in range(1, 51):
            writer.add_message(good, base + n * 2_000_000, json.dumps({"n": n}).encode(),
                               base + n * 2_000_000, n)
        writer.add_message(odd, base + 200_000_000, b"\x00", base, 0)
        writer.add_message(good, base + 300_000_000, b'{"n": "three"}', base, 51)
        writer.finish()
    monkeypatch.syspath_prepend(str(PLANS))
    importlib.import_module("demo_components")  # registered, as a launch of its plan does
    session = open_session(load_domain(None))
    heard: list[int] = []
    subscriber = session.declare_subscriber(
        "zccm/talk/**", lambda s: heard.append(json.loads(s.payload.to_bytes())["n"]))
    try:
        time.sleep(0.3)
        stats = Player(session, source, rate=1.0, remap={}).run()
        wait_for(lambda: len(heard) >= 50)
    finally:
        subscriber.undeclare()
        session.close()
    assert heard == list(range(1, 51)) and stats.published == 50
    assert any("message encoding 'cbor' is not json" in r for r in stats.skipped)
    assert any("a message does not match demo_components.Count" in r for r in stats.skipped)
    assert len(stats.errors_ms) == 50


def test_bad_recordings_give_clear_errors(procs: Processes, tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"this is not an mcap file at all")
    for command in (["info", str(garbage)], ["replay", str(garbage)],
                    ["info", str(tmp_path / "missing.mcap")]):
        result = procs.run(*command)
        assert result.returncode == 1, (command, result.stderr)
        assert "Traceback" not in result.stderr and str(tmp_path) in result.stderr


def test_replaying_frames_into_a_fresh_detector_gives_the_same_observations(
        procs: Processes, tmp_path: Path) -> None:
    plan = video_plan(tmp_path)
    first = tmp_path / "first.mcap"
    result = procs.run("launch", str(plan), "--out", str(tmp_path / "a"), "--duration", "30",
                       "--record", str(first), cwd=PLANS)
    assert result.returncode == 0, result.stderr[-3000:]
    second = tmp_path / "second.mcap"
    result = procs.run("replay", str(first), "--replace", "camera", "--record", str(second),
                       "--out", str(tmp_path / "b"), "--linger", "1", timeout=90, cwd=PLANS)
    assert result.returncode == 0, result.stderr[-3000:]

    def observations(path: Path) -> list[bytes]:
        return [data for topic, _, data, _ in messages(path)
                if topic.endswith("detector/observation")]

    assert len(observations(first)) == 30
    assert observations(second) == observations(first)  # byte for byte



def test_replay_options_select_remap_and_loop(tmp_path: Path, domain_port: int,
                                              monkeypatch) -> None:
    from mcap.writer import Writer

    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    monkeypatch.syspath_prepend(str(PLANS))
    importlib.import_module("demo_components")  # registered, as a launch of its plan does
    source = tmp_path / "ticks.mcap"
    with source.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("demo_components.Count", "jsonschema", b"{}")
        meta = {"zccm.encoding": "application/json;demo_components.Count",
                "zccm.type": "demo_components.Count", "zccm.kind": "json"}
        count = writer.register_channel("zccm/talk/talker/count", "json", schema, meta)
        clock = writer.register_channel("zccm/talk/@clock", "json", schema, meta)
        for n in range(1, 21):  # 20 messages 10 ms apart, a clock tick beside each
            writer.add_message(count, n * 10_000_000, json.dumps({"n": n}).encode(), 0, n)
            writer.add_message(clock, n * 10_000_000, json.dumps({"n": -n}).encode(), 0, n)
        writer.finish()
    session = open_session(load_domain(None))
    heard: list[tuple[str, int]] = []
    subscriber = session.declare_subscriber(
        "zccm/**", lambda s: heard.append((str(s.key_expr),
                                           json.loads(s.payload.to_bytes())["n"])))
    clock_heard: list[int] = []
    clock_subscriber = session.declare_subscriber(
        "zccm/talk/@clock", lambda s: clock_heard.append(json.loads(s.payload.to_bytes())["n"]))
    try:
        time.sleep(0.3)
        # seconds 0.05 to 0.1 of the recording (messages 6 to 11), on another key, twice
        stop = threading.Event()
        player = Player(session, source, rate=0, start=0.05, end=0.1, loop=True,
                        remap={"zccm/talk/talker": "zccm/other/talker"}, stop=stop)
        runner = threading.Thread(target=player.run)
        runner.start()
        wait_for(lambda: len([h for h in heard if h[0].startswith("zccm/other")]) >= 12)
        stop.set()
        runner.join(5)
        Player(session, source, rate=0, clock=True, topics=["@clock", "*/@clock"]).run()
        wait_for(lambda: len(clock_heard) >= 20)
    finally:
        subscriber.undeclare()
        clock_subscriber.undeclare()
        session.close()
    other = [n for key, n in heard if key == "zccm/other/talker/count"]
    assert other[:12] == [6, 7, 8, 9, 10, 11] * 2
    assert not [key for key, _ in heard if key == "zccm/talk/talker/count"]
    assert clock_heard[:20] == [-n for n in range(1, 21)]  # the clock only with clock=True


def test_a_recording_splits_by_duration_and_ends_each_file(tmp_path: Path, domain_port: int,
                                                           monkeypatch) -> None:
    from zccm.data.recording import Recorder

    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    session = open_session(load_domain(None))
    recorder = Recorder(session, tmp_path / "split.mcap", deployment="talk", split_duration=0.4,
                        compression="lz4", metadata={"plan": "none"})
    recorder.start()
    try:
        time.sleep(0.2)
        for n in range(120):  # 1.2 s at 100 Hz
            session.put("zccm/talk/talker/count", json.dumps({"n": n}),
                        encoding="application/json;demo_components.Count")
            time.sleep(0.01)
    finally:
        stats = recorder.stop()
        session.close()
    assert len(stats.files) >= 3 and stats.files[0].name == "split-0000.mcap"
    total = 0
    for path in stats.files:
        found = contents(path)
        assert found.complete and found.metadata["zccm"] == {"plan": "none"}
        total += found.messages
    assert total == stats.written == 120


def test_replay_paces_by_log_time_or_by_the_messages_stamps(domain_port: int,
                                                           monkeypatch) -> None:
    """The release-0.1 camera run's clock ran at 2x: its poses of the first 2 s hold 1.02 s
    of log time and 1.95 s of stamps, so paced by their stamps they take twice as long."""
    from zccm.data.replay import stamp_ns

    old = ROOT / "tests" / "data" / "recorded_v0_1.mcap"
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    session = open_session(load_domain(None))
    took = {}
    try:
        for timing in ("log", "stamp"):
            player = Player(session, old, rate=1.0, end=2.0, topics=["pioneer/pose"],
                            timing=timing)
            started = time.perf_counter()
            stats = player.run()
            took[timing] = time.perf_counter() - started
            assert stats.published > 150
    finally:
        session.close()
    assert 1.6 < took["stamp"] / took["log"] < 2.4, took
    first = next(Player(None, old, rate=0.0, topics=["pioneer/pose"]).samples())
    assert stamp_ns(first) == 10_000_000  # its stamp: 0.01 s on the deployment clock


def test_no_sample_stops_a_recording_or_makes_it_import_code(tmp_path: Path, domain_port: int,
                                                            monkeypatch) -> None:
    """Whatever a stranger puts on the domain, the recording goes on: what cannot be written
    is dropped and counted by key and reason, the rest is in the file, and the summary says
    exactly what the file holds. A type name is only looked up, never imported."""
    import sys

    from zccm.data.recording import Recorder
    from zccm.model.message import ENVELOPE
    from zccm.wire.batch import batch_encoding

    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    session = open_session(load_domain(None))
    recorder = Recorder(session, tmp_path / "hostile.mcap", deployment="x")
    pose = "application/json;thesis.Pose2D"
    hostile = [  # key, payload, encoding, attachment
        ("zccm/x/a/before", b'{"n": 1}', "application/json;a.B", None),
        ("zccm/x/a/b", b'{"n": 2}', "application/json;a.B", ENVELOPE.pack(-1, 0, 1)),
        ("zccm/x/a/deep", b"[" * 100_000 + b"]" * 100_000, pose, ENVELOPE.pack(1, 1, 1)),
        ("zccm/x/a/code", b"{}", "application/json;numpy.f2py.__main__.X", None),
        ("zccm/x/a/blob", b"\x00" * 10, "application/octet-stream;a.C",
         ENVELOPE.pack(1, 1, 1) + b"not json {"),
        ("zccm/x/a/batch", b"\xff" * 7, batch_encoding(pose), None),
        ("zccm/x/a/pose", b'{"x": "far"}', pose, ENVELOPE.pack(1, 1, 1)),  # as it came
        ("zccm/x/a/after", b'{"n": 3}', "application/json;a.B", None),
    ]
    recorder.start()
    try:
        time.sleep(0.5)
        for key, payload, encoding, attachment in hostile:
            session.put(key, payload, encoding=encoding, attachment=attachment)
        wait_for(lambda: recorder.stats.written + recorder.stats.undecodable >= len(hostile),
                 timeout=10)
    finally:
        stats = recorder.stop()
        session.close()
    assert "numpy.f2py.__main__" not in sys.modules
    found = contents(tmp_path / "hostile.mcap")
    assert found.complete and found.messages == stats.written + stats.derived
    topics = {c["topic"] for c in found.channel_rows() if c["count"]}
    assert {"zccm/x/a/before", "zccm/x/a/after", "zccm/x/a/code", "zccm/x/a/pose"} <= topics
    assert set(stats.dropped) == {"zccm/x/a/b", "zccm/x/a/deep", "zccm/x/a/blob",
                                  "zccm/x/a/batch"}, stats.dropped
    assert "wall time -1 ns is not a time" in str(stats.dropped["zccm/x/a/b"])
    summary = "\n".join(stats.summary())
    assert f"recorded {found.messages} messages" in summary
    assert "dropped 4 samples" in summary and "zccm/x/a/deep: 1 x" in summary


def test_a_recording_names_what_its_senders_sent_and_it_never_heard(
        tmp_path: Path, here: InProcess) -> None:
    """By each sender's sequence numbers: in a recording begun before its run, a sender's
    first messages not heard are missing too; a sender begun again counts from 1 again; the
    same sample heard twice is no gap. Said when the recording ends, and kept in the file."""
    from zccm.data.recording import Recorder
    from zccm.model.message import ENVELOPE

    session = open_session(load_domain(None))
    recorder = Recorder(session, tmp_path / "gaps.mcap", deployment="g")
    sent = {"zccm/g/a/late": [2, 3, 5], "zccm/g/a/restarted": [1, 2, 3, 1, 3],
            "zccm/g/a/twice": [1, 2, 2, 3], "zccm/g/a/whole": [1, 2, 3]}
    recorder.start(from_start=True)
    try:
        time.sleep(0.5)
        for key, numbers in sent.items():
            for seq in numbers:
                session.put(key, b'{"n": 1}', encoding="application/json;a.B",
                            attachment=ENVELOPE.pack(1, 1, seq))
        wait_for(lambda: recorder.stats.written >= sum(map(len, sent.values())), timeout=10)
    finally:
        stats = recorder.stop()
        session.close()
    assert {key: str(gaps) for key, gaps in stats.missing.items()} == {
        "zccm/g/a/late": "2 (sequence numbers 1, 4)",
        "zccm/g/a/restarted": "1 (sequence numbers 2)"}
    summary = stats.summary()
    assert "warning: 3 messages never reached the recorder" in summary[1], summary
    assert summary[2:] == ["  zccm/g/a/late: 2 (sequence numbers 1, 4)",
                           "  zccm/g/a/restarted: 1 (sequence numbers 2)"]
    assert contents(tmp_path / "gaps.mcap").metadata["zccm.missing"] == {
        "zccm/g/a/late": "2 (sequence numbers 1, 4)",
        "zccm/g/a/restarted": "1 (sequence numbers 2)"}
    info = here.run("info", str(tmp_path / "gaps.mcap"))
    assert ("warning: zccm/g/a/late: 2 (sequence numbers 1, 4) never reached the recorder"
            in info.stderr), info.stderr


def test_a_recording_joined_late_counts_from_each_senders_first_message() -> None:
    from zccm.data.recording import Gaps

    gaps = Gaps()
    for seq in (40, 41, 45, *range(47, 60), 70):
        gaps.heard(seq, from_start=False)
    assert str(gaps) == "14 (sequence numbers 42-44, 46, 60-69)"
    gaps.heard(80, from_start=False)
    assert str(gaps) == "23 (sequence numbers 42-44, 46, 60-69, ...)"


def test_a_recording_whose_disk_fills_says_so_and_stops_taking(tmp_path: Path, domain_port: int,
                                                              monkeypatch) -> None:
    """A full disk ends the recording, not the run: the subscriptions go at once (nothing
    queues in memory behind a dead writer) and the summary says it stopped early."""
    import errno
    import io

    import zccm.data.recording as recording

    class Full(io.FileIO):
        def write(self, data) -> int:  # type: ignore[override]
            if self.tell() + len(data) > 20_000:
                raise OSError(errno.ENOSPC, "No space left on device")
            return super().write(data)

    monkeypatch.setattr(recording, "open_partial",
                        lambda path: Full(str(path) + ".partial", "w"))
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    session = open_session(load_domain(None))
    recorder = recording.Recorder(session, tmp_path / "full.mcap", deployment="talk",
                                  compression="none")
    recorder.start()
    try:
        time.sleep(0.3)
        for n in range(3000):
            session.put("zccm/talk/talker/count", json.dumps({"n": n, "pad": "x" * 100}),
                        encoding="application/json;demo_components.Count")
        wait_for(lambda: recorder.stats.failure)
        wait_for(lambda: not recorder._thread.is_alive())  # type: ignore[union-attr]
    finally:
        stats = recorder.stop()
        session.close()
    assert "No space left on device" in stats.failure
    assert "the recording stopped early: cannot write" in "\n".join(stats.summary())
    assert stats.files == [tmp_path / "full.mcap.partial"]  # where what was written is
