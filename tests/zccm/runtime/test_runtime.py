"""The runtime in one process: executor, bindings, servant and facet binding, without launch."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
import zenoh

from tests.conftest import PLANS, wait_for
from zccm import Component, Facet, Interface, Message
from zccm.deploy.plan import load_plan
from zccm.errors import AdminError, RemoteError
from zccm.model.clock import WallClock
from zccm.model.lifecycle import State, Transition
from zccm.model.message import Envelope, message_type
from zccm.runtime.container import Container
from zccm.runtime.counters import Counters
from zccm.runtime.executor import Executor
from zccm.wire.protocol import AttributeValues, InstanceInfo, StateReply, ask


def running(session: zenoh.Session, plan_name: str, tmp_path: Path,
            overrides: list[str] | None = None) -> Container:
    plan = load_plan(PLANS / plan_name, overrides=overrides or [])
    container = Container(session, plan.part(plan.nodes[0]), tmp_path)
    for transition in (Transition.CONFIGURE, Transition.ACTIVATE):
        for name in plan.start_order():
            container.runtimes[name].transition(transition)
    return container


# -- the executor alone ------------------------------------------------------------------
def make_executor(errors: list[str]) -> Executor:
    executor = Executor("unit", threading.Lock(), WallClock(), threading.Event(), Counters(),
                        lambda exc, where: errors.append(f"{where}: {exc}"))
    executor.start()
    return executor


def test_the_executor_runs_one_item_at_a_time_under_the_lock() -> None:
    errors: list[str] = []
    executor = make_executor(errors)
    inside, overlaps, held = [0], [0], []

    def item() -> None:
        held.append(executor.lock.locked())
        inside[0] += 1
        overlaps[0] = max(overlaps[0], inside[0])
        time.sleep(0.001)
        inside[0] -= 1

    for _ in range(50):
        threading.Thread(target=executor.submit, args=(item,)).start()
    assert executor.call(lambda: 42) == 42  # queued behind whatever was submitted before it
    wait_for(lambda: len(held) == 50)
    assert overlaps[0] == 1 and all(held)
    executor.close()


def test_the_executor_hands_back_results_and_reports_failures() -> None:
    errors: list[str] = []
    executor = make_executor(errors)
    with pytest.raises(ZeroDivisionError):
        executor.call(lambda: 1 / 0)

    def broken() -> None:
        raise RuntimeError("boom")

    executor.submit(broken)
    executor.call(lambda: None)
    assert errors == ["broken: boom"]  # the caller-less item's failure goes to on_error
    executor.close()


# -- a hosted instance -------------------------------------------------------------------
def test_finish_from_run_changes_state_on_the_worker(session: zenoh.Session,
                                                     tmp_path: Path) -> None:
    container = running(session, "talk.yaml", tmp_path)
    try:
        caller = container.runtimes["caller"]
        seen: list[str] = []
        original = caller.finish

        def spy(result: object) -> None:
            seen.append(threading.current_thread().name)
            seen.append(str(caller.executor.lock.locked()))
            original(result)

        caller.finish = spy  # type: ignore[method-assign]
        wait_for(lambda: caller.state is State.FINISHED)
        assert seen == ["zccm-caller", "True"]
        assert caller.result["add"] == 5.0
        assert "RemoteError" in caller.result["divide"] and "ZeroDivisionError" in \
            caller.result["divide"]
    finally:
        container.shutdown()


def test_bindings_deliver_in_order_and_count_every_drop(session: zenoh.Session,
                                                        tmp_path: Path) -> None:
    container = running(session, "talk.yaml", tmp_path, ["talker.limit=0", "talker.rate=200"])
    try:
        listener = container.runtimes["listener"]
        wait_for(lambda: listener.counters.received >= 20)
        heard = list(listener.component.heard)  # type: ignore[attr-defined]
        assert heard == list(range(1, len(heard) + 1))
        wrong = session.declare_publisher("zccm/talk/listener/count",
                                          encoding=zenoh.Encoding("application/json;Nope"))
        time.sleep(0.3)
        wrong.put(b'{"n": 1}', attachment=Envelope(1, 1, 1).pack())
        wait_for(lambda: listener.counters.dropped == 1)
        wrong.undeclare()
        info = ask(session, "zccm/talk/listener/@admin/info", InstanceInfo)
        assert info.counters["dropped"] == 1 and info.state == "active"
        assert [p.links for p in info.ports if p.name == "count"] == [["talker.count"]]
    finally:
        container.shutdown()


def test_admin_writes_go_through_the_executor(session: zenoh.Session, tmp_path: Path) -> None:
    container = running(session, "talk.yaml", tmp_path, ["talker.limit=0"])
    try:
        key = "zccm/talk/talker/@admin/"
        changed = ask(session, key + "set", AttributeValues,
                      request=AttributeValues(values={"rate": 5}))
        assert changed.values["rate"] == 5.0
        with pytest.raises(AdminError, match="InvalidAttributes: unknown attributes: speed"):
            ask(session, key + "set", AttributeValues, request=AttributeValues(values={"speed": 1}))
        with pytest.raises(AdminError, match=r"LifecycleError: .*cannot remove"):
            ask(session, key + "remove", StateReply)
        assert ask(session, key + "passivate", StateReply).state == "passive"
        assert container.runtimes["talker"].state is State.PASSIVE
    finally:
        container.shutdown()


# -- facets bind explicitly, never by accident -------------------------------------------
class Lifecycle(Interface):
    def configure(self, level: int) -> int: ...


class Starter(Interface):
    def start(self) -> bool: ...


class Other(Interface):
    def start(self) -> bool: ...


def test_an_operation_named_like_a_framework_method_must_be_bound() -> None:
    with pytest.raises(TypeError, match=r"operation 'configure' has the name of a framework"
                                        r" method; bind it with @setup.operation\('configure'\)"):
        class Shadowing(Component):
            setup = Facet(Lifecycle)

    class Bound(Component):
        setup = Facet(Lifecycle)

        @setup.operation("configure")
        def set_level(self, level: int) -> int:
            return level * 2

    assert Bound.setup.method_name("configure") == "set_level"


def test_two_facets_sharing_an_operation_name_must_be_bound() -> None:
    with pytest.raises(TypeError, match="operation 'start' is also an operation of facet b"):
        class Ambiguous(Component):
            a = Facet(Starter)
            b = Facet(Other)

            def start(self) -> bool:
                return True

    class Both(Component):
        a = Facet(Starter)
        b = Facet(Other)

        @a.operation("start")
        def start_a(self) -> bool:
            return True

        @b.operation("start")
        def start_b(self) -> bool:
            return False

    assert (Both.a.method_name("start"), Both.b.method_name("start")) == ("start_a", "start_b")
    with pytest.raises(TypeError, match="has no operation 'stop'"):
        Both.a.operation("stop")


def test_a_receptacle_answers_any_thread_of_its_instance(session: zenoh.Session,
                                                    tmp_path: Path) -> None:
    container = running(session, "talk.yaml", tmp_path)
    try:
        caller = container.runtimes["caller"]
        wait_for(lambda: caller.state is State.FINISHED)
        proxy = caller.component.arithmetic  # type: ignore[attr-defined]
        assert proxy.add(1, 2, timeout=10.0) == 3.0  # after the 3 s of slow()
        with pytest.raises(RemoteError, match="ZeroDivisionError"):
            proxy.divide(1, 0)
    finally:
        container.shutdown()


# -- wire names --------------------------------------------------------------------------
def test_wire_names_are_declared_and_former_ones_still_resolve(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from zccm.interfaces.thesis import Pose2D, SensorObservation
    from zccm.interfaces.vision import Image

    assert Pose2D.type_name() == "thesis.Pose2D" and Image.type_name() == "vision.Image"
    assert message_type("zccm.interfaces.thesis.SensorObservation") is SensorObservation
    assert message_type("thesis.SensorObservation") is SensorObservation
    assert message_type("no.such.Type") is None
    import sys

    # a name from the wire or a file is looked up, never imported: not the standard
    # library's, not an installed package's, not a module on the path
    (tmp_path / "planted.py").write_text("import pathlib\npathlib.Path(__file__)"
                                         ".with_name('ran').touch()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for module in ("antigravity", "numpy.f2py.__main__", "planted"):
        assert message_type(f"{module}.Page") is None
        assert module not in sys.modules
    assert not (tmp_path / "ran").exists()

    class Local(Message):
        value: int

    assert Local.type_name().endswith("Local") and message_type(Local.type_name()) is Local


def test_a_container_that_shuts_down_leaves_no_thread_in_zenoh(
        session: zenoh.Session, tmp_path: Path) -> None:
    """A pump still blocked in Zenoh when Python exits is ended by CPython inside Rust's
    frames, and the process aborts with ``FATAL: exception not rethrown``: when shutdown
    returns, every pump and worker has left, even a pump kept busy at 500 Hz by a slow
    handler. (Without the join it passed too: the pumps happened to be out in time.)"""
    container = running(session, "latest.yaml", tmp_path, ["talker.limit=0"])
    time.sleep(0.3)
    names = {f"zccm-{name}" for name in container.runtimes}
    container.shutdown()
    left = [t.name for t in threading.enumerate()
            if any(t.name == n or t.name.startswith(f"{n}-") for n in names)]
    assert left == []
