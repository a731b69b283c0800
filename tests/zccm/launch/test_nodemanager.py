"""A node manager is where launchers on different hosts meet: one launch of a deployment's
node at a time, checked and started under one lock."""

from __future__ import annotations

import subprocess

import pytest
import zenoh

from tests.conftest import wait_for
from zccm.errors import AdminError
from zccm.launch.hosts import LocalHost
from zccm.launch.nodemanager import NodeManager
from zccm.wire import keys, protocol
from zccm.wire.protocol import Ack, Assignment, ContainerHandle, ContainerStatus, NodeRuns


def test_a_second_launcher_of_a_live_deployment_is_refused_naming_the_first(
        session: zenoh.Session, monkeypatch: pytest.MonkeyPatch) -> None:
    def start(host: LocalHost, assignment: Assignment) -> None:  # a container stand-in
        host.process = subprocess.Popen(["sleep", "60"], text=True)

    monkeypatch.setattr(LocalHost, "start", start)
    manager = NodeManager(session, "robot")

    def ask(deployment: str, claim: str) -> str:
        assignment = Assignment(node="robot", part={"deployment": deployment},
                                search_path=".", domain={}, out_dir=".",
                                launcher=keys.launch_claim(deployment, "robot", claim))
        return protocol.ask(session, keys.node_manager("robot", "start"), ContainerHandle,
                            request=assignment).handle

    try:
        first = "1766282400000000000_aaaa_lab-pc"
        assert ask("demo", first)
        assert ask("demo", first)  # its own launcher again: a restart
        with pytest.raises(AdminError, match=r"NodeBusy: deployment demo is already live: "
                                             r"node robot is launched on lab-pc at \d{4}-"):
            ask("demo", "1766282400000000001_bbbb_other-pc")
        assert ask("other", "1766282400000000001_bbbb_other-pc")  # another deployment
    finally:
        manager.close()


def test_a_stalled_container_is_reported_running_and_an_ended_one_with_its_code(
        session: zenoh.Session, monkeypatch: pytest.MonkeyPatch) -> None:
    """A container whose token lapsed (SIGSTOP, a hang) but whose process runs was reported
    not alive, and its launcher called it ended (exit code None) and left it running."""
    def start(host: LocalHost, assignment: Assignment) -> None:
        host.process = subprocess.Popen(["sleep", "60"], text=True)

    monkeypatch.setattr(LocalHost, "start", start)
    monkeypatch.setattr(LocalHost, "alive", lambda host: False)  # its token has lapsed
    manager = NodeManager(session, "robot")
    try:
        assignment = Assignment(node="robot", part={"deployment": "demo"}, search_path=".",
                                domain={}, out_dir=".", launcher=keys.launch_claim(
                                    "demo", "robot", "1766282400000000000_aaaa_lab-pc"))
        handle = protocol.ask(session, keys.node_manager("robot", "start"), ContainerHandle,
                              request=assignment)

        def status() -> ContainerStatus:
            return protocol.ask(session, keys.node_manager("robot", "status"),
                                ContainerStatus, request=handle)

        assert (status().alive, status().exit_code) == (True, None)
        [host] = manager.containers.values()
        assert host.process is not None
        host.process.kill()
        host.process.wait()
        assert (status().alive, status().exit_code) == (False, -9)
    finally:
        manager.close()


def test_a_run_whose_launcher_is_gone_is_adopted_and_the_old_launcher_cannot_end_it(
        session: zenoh.Session, monkeypatch: pytest.MonkeyPatch) -> None:
    def start(host: LocalHost, assignment: Assignment) -> None:
        host.process = subprocess.Popen(["sleep", "60"], text=True)

    monkeypatch.setattr(LocalHost, "start", start)
    manager = NodeManager(session, "robot", orphan_grace=0.5)
    old = keys.launch_claim("demo", "robot", "1766282400000000000_aaaa_lab-pc")
    new = keys.launch_claim("demo", "robot", "1766282400000000009_bbbb_laptop")
    token = session.liveliness().declare_token(old)
    try:
        handle = protocol.ask(session, keys.node_manager("robot", "start"), ContainerHandle,
                              request=Assignment(node="robot", part={"deployment": "demo"},
                                                 search_path=".", domain={}, out_dir=".",
                                                 launcher=old)).handle

        def runs() -> NodeRuns:
            return protocol.ask(session, keys.node_manager("robot", "runs"), NodeRuns)

        def adopt(claim: str) -> None:
            protocol.ask(session, keys.node_manager("robot", "adopt"), Ack,
                         request=ContainerHandle(handle=handle, launcher=claim))

        wait_for(lambda: runs().running[0].launcher_seen)
        [running] = runs().running
        assert (running.deployment, running.launcher, running.alive) == ("demo", old, True)
        with pytest.raises(AdminError, match="NodeBusy: deployment demo has its launcher "
                                             r"\(node robot is launched on lab-pc at .*\): "
                                             "--adopt takes over only a run whose launcher"):
            adopt(new)
        token.undeclare()
        wait_for(lambda: not runs().running[0].launcher_seen)
        adopt(new)
        status = protocol.ask(session, keys.node_manager("robot", "status"), ContainerStatus,
                              request=ContainerHandle(handle=handle))
        assert (status.alive, status.launcher) == (True, new)
        with pytest.raises(AdminError, match="Adopted: the run of demo on node robot was "
                                             "adopted: it is launched on laptop"):
            protocol.ask(session, keys.node_manager("robot", "stop"), Ack,
                         request=ContainerHandle(handle=handle, launcher=old))
        with pytest.raises(AdminError, match="Adopted: the run of demo on node robot was "):
            protocol.ask(session, keys.node_manager("robot", "start"), ContainerHandle,
                         request=Assignment(node="robot", part={"deployment": "demo"},
                                            search_path=".", domain={}, out_dir=".",
                                            launcher=old))  # a restart by the old launcher
        # the new claim never showed up: its grace counts from the adoption, then it ends
        wait_for(lambda: (manager.reap(), runs().ended)[1], timeout=10)
        [ended] = runs().ended
        assert ended.deployment == "demo" and ended.handle == handle
        assert ended.reason.startswith("its launcher had been gone for ")
        assert ended.reason.endswith("past the domain's operator grace (0.5 s)")
        assert runs().running == []
        # the old launcher, asking after its container once it ended, learns who took it
        status = protocol.ask(session, keys.node_manager("robot", "status"), ContainerStatus,
                              request=ContainerHandle(handle=handle, launcher=old))
        assert (status.alive, status.launcher) == (False, new)
    finally:
        manager.close()
