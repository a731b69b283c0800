"""Batches: the batcher and flusher alone, then a burst between two containers, recorded."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import pytest
import zenoh
from mcap.reader import make_reader

from tests.conftest import PLANS, Processes, read_launch, two_nodes, wait_for
from zccm.cli.introspect import echo
from zccm.data.recording import Recorder
from zccm.deploy.domain import Domain
from zccm.deploy.plan import load_plan
from zccm.errors import DecodeError
from zccm.runtime import batching
from zccm.runtime.batching import Batcher, Flusher
from zccm.runtime.container import Container
from zccm.runtime.counters import Counters
from zccm.wire.batch import pack_batch, unbatched, unpack_batch

MESSAGE = "application/json;demo_components.Count"
BATCH = f"zccm/batch;{MESSAGE}"


class Wire:
    """A publisher's put, noting what it was given."""

    def __init__(self) -> None:
        self.samples: list[tuple[bytes, bytes | None, str | None]] = []

    def put(self, payload: bytes, attachment: bytes | None = None,
            encoding: str | None = None) -> None:
        self.samples.append((payload, attachment, encoding))

    def messages(self) -> list[bytes]:
        """Every payload in the order it went, batches opened."""
        out = []
        for payload, attachment, encoding in self.samples:
            out += [body for _, body, _ in unbatched(encoding or MESSAGE, payload, attachment)]
        return out


@pytest.fixture
def flusher() -> Iterator[Flusher]:
    flusher = Flusher()
    yield flusher
    flusher.close()


def test_a_burst_goes_alone_at_first_then_in_one_batch(flusher: Flusher) -> None:
    wire, counters = Wire(), Counters()
    batcher = Batcher(wire.put, MESSAGE, flusher, counters, [])
    start = time.time_ns() + 200_000_000  # the batch's deadline 0.2 s ahead, for the test
    batcher.push(b"0", b"e0", start)
    assert wire.samples == [(b"0", b"e0", None)]  # put before push returned: no wait
    pushes = batching.RUN + 10
    for n in range(1, pushes):  # 1 us apart: a burst
        batcher.push(str(n).encode(), b"e%d" % n, start + n * 1000)
    assert len(wire.samples) == batching.RUN  # a short burst is never held back
    wait_for(lambda: len(wire.samples) == batching.RUN + 1, timeout=2.0, poll=0.001)
    assert time.time_ns() >= start + batching.RUN * 1000 + batching.WINDOW_NS  # its deadline
    payload, attachment, encoding = wire.samples[-1]
    assert encoding == BATCH and attachment is None
    assert unpack_batch(payload) == [(b"e%d" % n, str(n).encode())
                                     for n in range(batching.RUN, pushes)]
    assert wire.messages() == [str(n).encode() for n in range(pushes)]
    assert counters.batches == 1


def test_pushes_a_window_apart_are_never_batched(flusher: Flusher) -> None:
    wire, counters = Wire(), Counters()
    batcher = Batcher(wire.put, MESSAGE, flusher, counters, [])
    for n in range(5):
        batcher.push(b"x", b"e", n * batching.WINDOW_NS)
    assert [encoding for _, _, encoding in wire.samples] == [None] * 5
    assert counters.batches == 0


def test_a_full_batch_goes_at_once_and_a_large_message_after_what_it_held(
        flusher: Flusher) -> None:
    wire = Wire()
    batcher = Batcher(wire.put, MESSAGE, flusher, Counters(), [])
    clock = iter(range(10**6, 10**9, 100))  # 0.1 us apart
    for n in range(batching.RUN + batching.MOST_RECORDS):
        batcher.push(b"%d" % n, b"e", next(clock))
    assert len(wire.samples) == batching.RUN + 1  # then a full batch, without the flusher
    assert len(unpack_batch(wire.samples[-1][0])) == batching.MOST_RECORDS
    batcher.push(b"small", b"e", next(clock))
    large = bytes(batching.LARGEST + 1)
    batcher.push(large, b"e", next(clock))
    assert wire.samples[-1] == (large, b"e", None)
    last = b"%d" % (batching.RUN + batching.MOST_RECORDS - 1)
    assert wire.messages()[-3:] == [last, b"small", large]  # nothing passed another


def test_closing_the_flusher_puts_what_is_held_and_later_pushes_go_alone() -> None:
    wire, flusher = Wire(), Flusher()
    batcher = Batcher(wire.put, MESSAGE, flusher, Counters(), [])
    now = time.time_ns() + 10**9  # deadlines a second away: only the close can put them
    sent = [b"%d" % n for n in range(batching.RUN + 5)]
    for n, payload in enumerate(sent):
        batcher.push(payload, b"e", now + n * 1000)
    assert len(wire.samples) == batching.RUN  # the rest held
    flusher.close()
    assert wire.messages() == sent
    batcher.push(b"later", b"e", now + len(sent) * 1000)
    assert wire.messages() == [*sent, b"later"]
    assert wire.samples[-1] == (b"later", b"e", None)


def test_the_end_of_a_step_puts_the_batches_it_opened(flusher: Flusher) -> None:
    wire, opened = Wire(), []
    batcher = Batcher(wire.put, MESSAGE, flusher, Counters(), opened)
    now = time.time_ns() + 10**9  # a deadline a second away: only the step's end puts it
    sent = [b"%d" % n for n in range(batching.RUN + 3)]
    for n, payload in enumerate(sent):
        batcher.push(payload, b"e", now + n * 1000)
    assert opened == [batcher] and len(wire.samples) == batching.RUN
    batching.flush_opened(opened)
    assert opened == [] and wire.messages() == sent
    for n in range(3 * batching.MOST_RECORDS):  # batches opened outside a step, put full
        batcher.push(b"more", b"e", now + (len(sent) + n) * 1000)
    assert opened == [batcher]  # listed once, however many batches it opened


def test_a_lone_push_waits_for_the_batch_being_put_before_it(flusher: Flusher) -> None:
    """The lone push takes no lock when nothing is held; a batch on its way is still held."""
    wire, putting, release = Wire(), threading.Event(), threading.Event()

    def slow_put(payload: bytes, attachment: bytes | None = None,
                 encoding: str | None = None) -> None:
        if encoding is not None:  # the batch: stays in its put until released
            putting.set()
            release.wait(5)
        wire.put(payload, attachment, encoding)

    batcher = Batcher(slow_put, MESSAGE, flusher, Counters(), [])
    now = time.time_ns() + 10**9
    for n in range(batching.RUN + 3):
        batcher.push(b"%d" % n, b"e", now + n * 1000)
    flushing = threading.Thread(target=batcher.flush)
    flushing.start()
    assert putting.wait(5)
    lone = threading.Thread(target=batcher.push, args=(b"lone", b"e", now + 10**9))
    lone.start()
    lone.join(0.2)
    assert lone.is_alive()  # waiting its turn
    release.set()
    flushing.join(5)
    lone.join(5)
    assert wire.messages() == [b"%d" % n for n in range(batching.RUN + 3)] + [b"lone"]


class Looks:
    """A flusher that only notes when it was asked to look."""

    def __init__(self) -> None:
        self.asked: list[int] = []

    def due(self, batcher: Batcher, at: int) -> bool:
        self.asked.append(at)
        return True


def test_a_sender_that_puts_its_own_batches_is_looked_at_less_often() -> None:
    wire, looks = Wire(), Looks()
    batcher = Batcher(wire.put, MESSAGE, looks, Counters(), [])  # type: ignore[arg-type]
    clock = iter(range(10**9, 10**12, 1000))  # 1 us apart: one long burst
    for _ in range(batching.RUN + 1):
        batcher.push(b"x", b"e", next(clock))
    assert len(looks.asked) == 1  # armed once, with the first batch's deadline
    waits = []
    for _ in range(8):  # the sender puts each batch itself, then opens the next
        batcher.flush()
        now = next(clock)
        batcher.push(b"x", b"e", now)
        waits.append(batcher.on_timer(now) - now)  # type: ignore[operator]
    assert waits[:3] == [2 * batching.WINDOW_NS, 4 * batching.WINDOW_NS,
                         8 * batching.WINDOW_NS]
    assert waits[-1] == batching.LONGEST_LOOK_NS
    assert len(looks.asked) == 1  # no batch of the burst asked again
    held = len(wire.messages())
    quiet = 10**12 + batching.LONGEST_LOOK_NS  # the sender went quiet: its batch is put
    assert batcher.on_timer(quiet) is None and len(wire.messages()) == held + 1
    later = [quiet + 1000 * n for n in range(1, batching.RUN + 2)]
    for at in later:  # a later burst is looked at from its first batch's deadline on
        batcher.push(b"y", b"e", at)
    assert looks.asked[1:] == [later[-1] + batching.WINDOW_NS]


def test_a_cut_batch_is_refused_saying_where() -> None:
    raw = pack_batch([(b"envelope", b"payload"), (b"e", b"p")])
    assert unpack_batch(raw) == [(b"envelope", b"payload"), (b"e", b"p")]
    with pytest.raises(DecodeError, match="batch record 2 runs 1 bytes past the end"):
        unpack_batch(raw[:-1])
    with pytest.raises(DecodeError, match="inside the record header at byte 23"):
        unpack_batch(raw[:26])
    assert unbatched(MESSAGE, b"{}", None) == [(MESSAGE, b"{}", None)]


# -- a burst between two containers ------------------------------------------------------
def burst_deployed(sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path,
                   domain: Domain) -> AbstractContextManager[tuple[Container, Container]]:
    return two_nodes(sessions, load_plan(PLANS / "burst.yaml"), ("sender", "receiver"),
                     tmp_path, domain, ["zccm/burst/tally/count", "zccm/burst/tally/frame"])


@pytest.mark.parametrize("batches", [True, False])
def test_a_burst_arrives_whole_and_in_order(sessions: tuple[zenoh.Session, zenoh.Session],
                                            tmp_path: Path, batches: bool) -> None:
    with burst_deployed(sessions, tmp_path, Domain(batching=batches)) as (sender, receiver):
        burster = sender.runtimes["burster"]
        tally: Any = receiver.runtimes["tally"].component
        burster.component.burst(5000)  # type: ignore[attr-defined]
        burster.component.burst(500, frame_bytes=1000)  # type: ignore[attr-defined]
        wait_for(lambda: len(tally.counts) == 5000 and len(tally.frames) == 500)
        assert tally.counts == list(range(1, 5001))
        assert tally.frames == list(range(1, 501))  # blobs with a header, batched too
        assert (burster.counters.batches > 0) == batches
        assert burster.counters.sent == 5500
        assert receiver.runtimes["tally"].counters.received == 5500


def test_a_latest_only_sink_takes_the_newest_of_a_batch(
        sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path) -> None:
    with burst_deployed(sessions, tmp_path, Domain()) as (sender, receiver):
        sender.runtimes["burster"].component.burst(5000)  # type: ignore[attr-defined]
        laggard = receiver.runtimes["laggard"]
        heard: list[int] = laggard.component.heard  # type: ignore[attr-defined]
        wait_for(lambda: heard and heard[-1] == 5000)
        assert heard == sorted(heard) and len(heard) < 5000
        assert len(heard) + laggard.counters.superseded == 5000


def test_a_recording_and_echo_hold_every_message_of_a_batch(
        sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path) -> None:
    echoed = tmp_path / "echo.jsonl"
    with burst_deployed(sessions, tmp_path, Domain()) as (sender, receiver):
        recorder = Recorder(sessions[1], tmp_path / "burst.mcap", deployment="burst")
        recorder.start()
        try:
            time.sleep(0.3)  # the recorder's subscription reaches the sender
            with echoed.open("w") as out:
                listening = threading.Thread(
                    target=echo, args=(sessions[1], "zccm/burst/burster/count", out),
                    kwargs={"count": 3000, "timeout": 20.0})
                listening.start()
                time.sleep(0.3)
                sender.runtimes["burster"].component.burst(3000)  # type: ignore[attr-defined]
                listening.join(30)
            tally: Any = receiver.runtimes["tally"].component
            wait_for(lambda: len(tally.counts) == 3000)
            assert sender.runtimes["burster"].counters.batches > 0
        finally:
            stats = recorder.stop()
    lines = [json.loads(line) for line in echoed.read_text().splitlines()]
    assert [line["data"]["n"] for line in lines] == list(range(1, 3001))
    assert [line["seq"] for line in lines] == list(range(1, 3001))
    assert stats.undecodable == 0
    with (tmp_path / "burst.mcap").open("rb") as stream:
        recorded = [(message.sequence, json.loads(message.data)["n"]) for _, channel, message
                    in make_reader(stream).iter_messages()
                    if channel.topic == "zccm/burst/burster/count"]
    assert recorded == [(n, n) for n in range(1, 3001)]


def test_what_a_step_pushed_goes_when_the_step_ends(
        sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """With a deadline of a minute, only the end of the worker's item can have put them."""
    with burst_deployed(sessions, tmp_path, Domain()) as (sender, receiver):
        monkeypatch.setattr(batching, "WINDOW_NS", 60 * 10**9)
        burster = sender.runtimes["burster"]
        tally: Any = receiver.runtimes["tally"].component
        burster.executor.submit(burster.component.burst, 100)  # type: ignore[attr-defined]
        wait_for(lambda: len(tally.counts) == 100)
        assert tally.counts == list(range(1, 101))
        assert burster.counters.batches == 1  # the first RUN alone, the others in one batch


def test_a_launch_reports_the_batches_its_sources_sent(procs: Processes,
                                                      tmp_path: Path) -> None:
    """Two container processes: bursts of 1000 twice a second, counted end to end."""
    result = procs.run("launch", str(PLANS / "burst.yaml"), "--out", str(tmp_path),
                       "--duration", "2", "--set", "burster.every=2", "--set", "burster.burst=1000")
    assert result.returncode == 0, result.stderr
    counters = read_launch(tmp_path)["instances"]
    burster, tally = counters["burster"]["counters"], counters["tally"]["counters"]
    assert burster["sent"] >= 1000 and burster["batches"] > 0
    assert tally["received"] >= 1000 and tally["dropped"] == 0
    summary = next(line for line in result.stderr.splitlines() if line.startswith("burster"))
    assert f"batches={burster['batches']}" in summary
