"""Shared memory for frames: the pool alone, and two containers of one host through it."""

from __future__ import annotations

import logging
from contextlib import AbstractContextManager
from pathlib import Path

import pytest
import zenoh
from zenoh import shm as zshm

from tests.conftest import PLANS, two_nodes, wait_for
from zccm import Component, EventSource, Message
from zccm.deploy.domain import Domain, load_domain
from zccm.deploy.plan import load_plan
from zccm.runtime import shm
from zccm.runtime.container import Container, component_types, receives_frames
from zccm.runtime.counters import Counters

MIB = 1 << 20


# -- the pool alone ----------------------------------------------------------------------
def test_small_payloads_stay_bytes_and_large_ones_go_into_the_pool() -> None:
    counters = Counters()
    pool = shm.SharedMemory("k", 4, counters, declared_bytes=lambda: 2 * MIB)
    assert pool.load(b"x" * 100) == b"x" * 100
    chunk = pool.load(b"\x07" * MIB)
    assert isinstance(chunk, zshm.ZShmMut)
    assert zenoh.ZBytes(chunk).to_bytes() == b"\x07" * MIB
    assert pool.chunk == 2 * MIB  # the declared bound, not the first frame, sizes it
    assert (counters.shm_sent, counters.shm_fallbacks) == (1, 0)


def test_a_frame_larger_than_the_pool_grows_it_and_says_so(
        caplog: pytest.LogCaptureFixture) -> None:
    counters = Counters()
    pool = shm.SharedMemory("k", 2, counters)
    pool.load(bytes(MIB))
    with caplog.at_level(logging.INFO, "zccm.shm"):
        assert isinstance(pool.load(bytes(3 * MIB)), zshm.ZShmMut)
    assert pool.chunk == 3 * MIB
    assert "outgrew the pool; now 6.0 MiB" in caplog.text
    assert counters.shm_fallbacks == 0


def test_a_full_pool_falls_back_to_the_network_counted_and_logged(
        caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(shm, "PATIENCE", 0.05)
    counters = Counters()
    pool = shm.SharedMemory("zccm/frames/painter/frame", 1, counters)
    held = pool.load(bytes(MIB))  # a sink still holds it
    with caplog.at_level(logging.WARNING, "zccm.shm"):
        second = pool.load(b"\x01" * MIB)
    assert second == b"\x01" * MIB  # sent all the same, over the network
    assert (counters.shm_sent, counters.shm_fallbacks) == (1, 1)
    assert "zccm/frames/painter/frame" in caplog.text and "is full" in caplog.text
    del held


def test_no_pool_at_all_is_one_warning_and_every_frame_counted(
        caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(size: int) -> None:
        raise zenoh.ZError("cannot create segment")

    monkeypatch.setattr(shm.shm, "ShmProvider", type("Refusing", (), {
        "default_backend": staticmethod(refuse)}))
    counters = Counters()
    pool = shm.SharedMemory("k", 4, counters)
    with caplog.at_level(logging.WARNING, "zccm.shm"):
        for _ in range(3):
            assert pool.load(bytes(MIB)) == bytes(MIB)
    assert counters.shm_fallbacks == 3
    assert caplog.text.count("/dev/shm") == 2  # the pool's failure, then the first fallback


def test_only_nodes_listening_on_this_machine_share_its_memory(tmp_path: Path) -> None:
    domain_file = tmp_path / "domain.yaml"
    domain_file.write_text("insecure: true\nnodes:\n"
                           "  here: {listen: ['tcp/127.0.0.1:17441']}\n"
                           "  there: {listen: ['tcp/192.0.2.7:17441']}\n"
                           "  client: {connect: ['tcp/127.0.0.1:17441']}\n")
    domain = load_domain(domain_file)
    assert domain.listens_here("here")
    assert not domain.listens_here("there")  # an address of another machine
    assert not domain.listens_here("client")  # could be anywhere
    assert Domain().listens_here("anything")  # the embedded domain: one machine
    assert Domain(shared_memory=False).settings()["transport/shared_memory/enabled"] is False


# -- two containers of one host ----------------------------------------------------------
def frames_deployed(sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path,
                    domain: Domain) -> AbstractContextManager[tuple[Container, Container]]:
    plan = load_plan(PLANS / "frames.yaml", overrides=["painter.width=1280", "painter.height=720"])
    return two_nodes(sessions, plan, ("camera_pc", "viewer"), tmp_path, domain,
                     ["zccm/frames/painter/frame"])


@pytest.mark.parametrize("shared", [True, False])
def test_frames_cross_containers_whole_and_in_order(
        sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path, shared: bool) -> None:
    with frames_deployed(sessions, tmp_path, Domain(shared_memory=shared)) as (camera, viewer):
        painter = camera.runtimes["painter"]
        checker = viewer.runtimes["checker"].component
        for level in range(40):
            painter.component.paint(level)  # type: ignore[attr-defined]
        wait_for(lambda: len(checker.levels) == 40,  # type: ignore[attr-defined]
                 describe=lambda: f"levels {checker.levels}; painter {painter.counters}; "
                 f"checker {viewer.runtimes['checker'].counters}")
        assert checker.levels == list(range(40))  # type: ignore[attr-defined]
        sent = painter.counters.shm_sent
        assert sent == (40 if shared else 0) and painter.counters.shm_fallbacks == 0
        pool = painter._outputs[0].shared
        assert (pool is not None) == shared
        if pool is not None:
            assert pool.chunk == 1280 * 720 * 3  # from the plan's attributes


def test_a_frame_above_the_declared_size_still_arrives_through_a_larger_pool(
        sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path) -> None:
    """The first frame, from the outgrown pool, arrives too: dropping that pool lost it in
    about one run of ten."""
    with frames_deployed(sessions, tmp_path, Domain()) as (camera, viewer):
        painter = camera.runtimes["painter"]
        checker = viewer.runtimes["checker"].component
        painter.component.paint(1)  # type: ignore[attr-defined]
        painter.component.paint(2, scale=2)  # type: ignore[attr-defined]
        wait_for(lambda: len(checker.levels) == 2)  # type: ignore[attr-defined]
        assert checker.levels == [1, 2]  # type: ignore[attr-defined]
        assert (painter.counters.shm_sent, painter.counters.shm_fallbacks) == (2, 0)


def test_a_domain_file_without_nodes_is_the_embedded_domain_with_its_settings(
        tmp_path: Path) -> None:
    domain_file = tmp_path / "no_shm.yaml"
    domain_file.write_text("shared_memory: false\n")
    domain = load_domain(domain_file)
    assert domain.embedded and not domain.shared_memory
    assert domain.endpoints_for("robot")[0] == Domain().endpoints_for("robot")[0]


def test_a_sink_in_the_same_container_gets_the_frame_without_a_pool(
        sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path) -> None:
    one_node = tmp_path / "frames.yaml"
    one_node.write_text((PLANS / "frames.yaml").read_text().replace("node: viewer",
                                                                    "node: camera_pc"))
    (tmp_path / "demo_components.py").write_text((PLANS / "demo_components.py").read_text())
    plan = load_plan(one_node)
    container = Container(sessions[0], plan.part("camera_pc"), tmp_path)
    try:
        assert container.runtimes["painter"]._outputs[0].shared is None
    finally:
        container.shutdown()


def test_a_pool_that_cannot_grow_still_takes_the_frames_that_fit(
        monkeypatch: pytest.MonkeyPatch) -> None:
    counters = Counters()
    pool = shm.SharedMemory("k", 2, counters)
    assert isinstance(pool.load(bytes(MIB)), zshm.ZShmMut)

    def refuse(size: int) -> None:
        raise zenoh.ZError("cannot create segment")

    monkeypatch.setattr(shm.shm, "ShmProvider", type("Refusing", (), {
        "default_backend": staticmethod(refuse)}))
    assert pool.load(bytes(4 * MIB)) == bytes(4 * MIB)  # over the network, counted
    assert pool.load(bytes(5 * MIB)) == bytes(5 * MIB)  # not tried again
    assert isinstance(pool.load(bytes(MIB)), zshm.ZShmMut)
    assert (counters.shm_sent, counters.shm_fallbacks) == (2, 2)


def test_a_frame_bound_that_names_no_attribute_is_refused_with_the_class() -> None:
    class Frame(Message):
        data: bytes

    with pytest.raises(TypeError, match="Blind: source 'frame' has max_bytes='frame_size'"):
        class Blind(Component):
            frame = EventSource(Frame, max_bytes="frame_size")


def test_only_a_container_that_receives_frames_tunes_its_heap() -> None:
    plan = load_plan(PLANS / "frames.yaml")
    assert receives_frames(component_types(plan.part("viewer")))  # the checker's sink
    assert not receives_frames(component_types(plan.part("camera_pc")))  # the painter sends
