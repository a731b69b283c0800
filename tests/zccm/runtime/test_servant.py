"""The admin servant against a stand-in for its instance (the ``Served`` protocol): reads
answered from what the instance shows, writes queued to it, no runtime at all."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
import zenoh

from tests.conftest import PLANS
from zccm.deploy.plan import load_plan
from zccm.errors import AdminError
from zccm.model.component import Component
from zccm.model.lifecycle import State, Transition, target_of
from zccm.runtime.counters import Counters
from zccm.runtime.servant import Servant
from zccm.wire import keys
from zccm.wire.protocol import AttributeValues, InstanceInfo, StateReply, ask


class Instance:
    """Just what a servant reads and asks: the work it queues runs at once."""

    def __init__(self, wiring: Any, cls: type[Component]) -> None:
        self.wiring, self.cls = wiring, cls
        self.component = cls(wiring.attributes)
        self.state, self.restarts, self.counters = State.CREATED, 0, Counters(sent=7)
        self.last_error, self.result, self.failures = "", None, []

    @property
    def last_drop(self) -> str:
        return ""

    def submit(self, work: Callable[..., None], *args: Any) -> None:
        work(*args)

    def fail(self, exc: BaseException, where: str) -> None:
        self.failures.append(where)

    def run_transition(self, transition: Transition) -> State:
        self.state = target_of(self.state, transition)
        return self.state


def test_the_servant_answers_for_its_instance(session: zenoh.Session) -> None:
    plan = load_plan(PLANS / "two_nodes.yaml")
    instance = Instance(plan.wiring("talker"), plan.instances["talker"].cls)
    servant = Servant(session, instance)
    admin = lambda op: keys.admin("two-nodes", "talker", op)  # noqa: E731
    try:
        info = ask(session, admin("info"), InstanceInfo, timeout=5.0)
        assert (info.node, info.state, info.counters["sent"]) == ("robot", "created", 7)
        [count] = [p for p in info.ports if p.name == "count"]
        assert count.links == ["listener.count"] and count.key == "zccm/two-nodes/talker/count"
        changed = ask(session, admin("set"), AttributeValues,
                      request=AttributeValues(values={"rate": 5}), timeout=5.0)
        assert changed.values["rate"] == 5.0 and instance.component.attributes.rate == 5.0
        with pytest.raises(AdminError, match="InvalidAttributes"):
            ask(session, admin("set"), AttributeValues,
                request=AttributeValues(values={"speed": 1}), timeout=5.0)
        state = ask(session, admin("configure"), StateReply, timeout=5.0)
        assert state.state == "configured" and instance.state is State.CONFIGURED
        with pytest.raises(AdminError, match="LifecycleError"):
            ask(session, admin("passivate"), StateReply, timeout=5.0)
        with pytest.raises(AdminError, match="UnknownOperation"):
            ask(session, admin("jump"), StateReply, timeout=5.0)
    finally:
        servant.undeclare()
