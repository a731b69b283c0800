"""When a launcher counts a container up (zccm/launch/launcher.py), without processes of zccm:
the tokens a container declares are stood in for by a session of the test."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from tests.conftest import wait_for
from zccm.deploy.domain import Domain
from zccm.deploy.plan import load_plan
from zccm.launch.hosts import ContainerWatch, LocalHost
from zccm.launch.launcher import Launcher
from zccm.wire import keys

PLANS = Path(__file__).resolve().parents[2] / "plans"


def test_instances_answering_are_not_up_until_their_container_declared_its_token(
        sessions: tuple[zenoh.Session, zenoh.Session], tmp_path: Path) -> None:
    """A container's instances answer while it still declares what comes after them (the
    clock's control): a launcher that asked on then found nobody serving the clock."""
    launcher_session, container_session = sessions
    plan = load_plan(PLANS / "simclock.yaml")
    launcher = Launcher(plan, Domain(), tmp_path)
    launcher.session = launcher_session
    launcher.watch = ContainerWatch(launcher_session, plan.name)
    stand_in = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                                text=True)
    host = LocalHost("main", lambda line: None, watch=launcher.watch)
    host.process = stand_in
    launcher.hosts["main"] = host
    tokens = [container_session.liveliness().declare_token(keys.alive(plan.name, "main", n))
              for n in launcher.names]
    returned = threading.Event()

    def wait() -> None:
        launcher.await_alive(set(launcher.names))
        returned.set()

    waiter = threading.Thread(target=wait, daemon=True)
    try:
        waiter.start()
        time.sleep(1.5)
        assert not returned.is_set(), "counted up before its container was"
        tokens.append(container_session.liveliness().declare_token(
            keys.container_alive(plan.name, "main", str(stand_in.pid))))
        wait_for(returned.is_set, timeout=30)
    finally:
        launcher.stop.set()
        waiter.join(timeout=30)
        for token in tokens:
            token.undeclare()
        launcher.watch.close()
        stand_in.kill()
        stand_in.wait()
