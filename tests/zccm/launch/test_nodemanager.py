"""A node manager is where launchers on different hosts meet: one launch of a deployment's
node at a time, checked and started under one lock."""

from __future__ import annotations

import subprocess

import pytest
import zenoh

from zccm.errors import AdminError
from zccm.launch.hosts import LocalHost
from zccm.launch.nodemanager import NodeManager
from zccm.wire import keys, protocol
from zccm.wire.protocol import Assignment, ContainerHandle, ContainerStatus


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
