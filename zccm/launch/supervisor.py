"""Supervision of a launched plan: what each instance is doing, restart policies, and the loss
of a container, until the launch is over (a duration, a stop, every finite instance settled).

The launcher (zccm/launch/launcher.py) brings the plan up and down; between the two it hands over to
``Supervisor.run``, which reads the instances' admin events and acts on them:
``restart: never | on-failure | always`` with ``max_restarts`` and a doubling ``backoff``;
a container that ended is started again with the instances whose policy allows it.

A launch with finite instances ends as soon as it can no longer finish (``blocked``): a
finite instance in error for good, an instance it depends on (through its sinks' sources
or its receptacles' providers, transitively, but for those the plan marks ``expendable``)
in error for good or lost with its container, or the clock's source lost. A launch
without finite instances says what it lost and goes on.

A container elsewhere that is no longer alive (hosts.py) has either ended (its node manager
says so) or its host is unreachable. An unreachable node's instances wait for it, for the
adoption window, if their restart policy allows: when its container is seen again it is
adopted back into the run; when only its node manager is, a new container is started. With
``restart: never``, or after the window, they are in error for good, and a container that
comes back is stopped.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

from zccm.deploy.plan import Plan
from zccm.errors import AdminError, LaunchError
from zccm.launch.console import Display
from zccm.model.lifecycle import State
from zccm.wire.protocol import AdminEvent, StateReply

UNREACHABLE = "unreachable"  # a tracked state of its own: not an error until given up on
LINGER = 12.0  # s a dead link's tokens and a third host's answers may lag past the lease


@dataclass
class Unreachable:
    """A node whose container's host went silent for the lease, since ``since``."""

    host: Any
    since: float
    names: list[str]
    adopt: bool  # every instance on it may restart: wait for it and take it back


@dataclass
class Isolation:
    """This host hears none of the others since ``since``: the nodes keep the run."""

    since: float
    nodes: list[str]
    rejoined: float | None = None  # when some of them were heard again


@dataclass
class Tracked:
    """What the launcher knows of one instance, from its events and answers."""

    name: str
    state: str = "starting"
    restarts: int = 0
    next_restart: float | None = None
    result: Any = None
    text: str = ""
    counters: dict[str, int] = field(default_factory=dict)


class BringUp(Protocol):
    """What the supervisor needs of the launcher to put a lost container back."""

    hosts: dict[str, Any]
    lease: float
    stuck_after: float  # no progress for this long is a hang (Domain.stuck_after)
    orphan_grace: float  # how long node managers keep a run whose launcher is gone

    def heard(self, node: str) -> bool: ...

    def adopted_away(self) -> str: ...

    def cut_off(self) -> list[str]: ...

    def routers_lost(self) -> list[str]: ...

    def restart_instance(self, name: str) -> StateReply: ...

    def state_of(self, name: str) -> StateReply: ...

    def start_host(self, node: str, instances: list[str] | None = None) -> None: ...

    def await_alive(self, names: set[str]) -> None: ...

    def bring_up(self, names: list[str]) -> None: ...


class Supervisor:
    """Follows a launched plan until it is over: tracks each instance's state from its admin
    events, restarts by policy, notices lost containers and hosts, and decides when a
    finite run has finished or can no longer finish."""

    def __init__(self, plan: Plan, names: list[str], launcher: BringUp,
                 display: Display) -> None:
        self.plan = plan
        self.names = names
        self.launcher = launcher
        self.display = display
        self.tracked = {name: Tracked(name) for name in names}
        self.events: queue.SimpleQueue[AdminEvent] = queue.SimpleQueue()
        self.reason = ""  # why the launch ended before its finite instances finished
        self.needs = _upstream(plan)
        self.unreachable: dict[str, Unreachable] = {}
        self.late: set[str] = set()  # nodes whose container is unheard but still working
        self.isolated: Isolation | None = None  # this host cut off from the others
        self.undecided: set[str] = set()  # silent nodes, until the others tell who is cut
        self.handed_over = False  # another launcher adopted the run while this was cut off

    def run(self, duration: float | None, stop: threading.Event) -> None:
        """Until ``duration`` has passed, ``stop`` is set, or every finite instance settled."""
        deadline = None if duration is None else time.monotonic() + duration
        finite = [n for n in self.names if self.plan.instances[n].finite]
        last_host_check = time.monotonic()
        while not stop.is_set() and not self.handed_over:
            with contextlib.suppress(queue.Empty):
                self.handle(self.events.get(timeout=0.1))
            now = time.monotonic()
            self._restart_due(now)
            if now - last_host_check > 0.5:
                self._check_hosts()
                last_host_check = now
            if deadline is not None and now >= deadline:
                self.display.line(f"{self.plan.name}: duration of {duration:g} s reached")
                return
            if finite and all(self.tracked[n].state == State.FINISHED.value for n in finite):
                return
            if finite and (reason := self.blocked(finite)):
                self.reason = reason
                self.display.line(f"{self.plan.name}: cannot finish: {reason}")
                return

    def _gone(self, name: str) -> bool:
        """In error, or lost with its container, with no restart to come."""
        tracked = self.tracked.get(name)
        return (tracked is not None and tracked.state == State.ERROR.value
                and tracked.next_restart is None)

    def blocked(self, finite: list[str]) -> str:
        """Why the finite instances can no longer all finish; empty while they can."""
        clock = self.plan.clock
        if clock is not None and self._gone(clock.source):
            return (f"{clock.source}, the clock's source, is gone "
                    f"({self.tracked[clock.source].text}): simulated time has stopped")
        for name in finite:
            if self.tracked[name].state == State.FINISHED.value:
                continue
            if self._gone(name):
                return f"{name} is in error ({self.tracked[name].text})"
            gone = sorted(n for n in self.needs[name] if self._gone(n))
            if gone:
                return (f"{name} depends on {', '.join(gone)}, in error for good "
                        f"({self.tracked[gone[0]].text})")
        return ""

    def handle(self, event: AdminEvent) -> None:
        tracked = self.tracked.get(event.instance)
        if tracked is None:
            return
        if event.kind == "progress":
            self.display.progress(event.instance, event.done or 0, event.total or 0, event.text)
            return
        if event.kind != "state" or event.state is None:
            return
        tracked.state = event.state
        policy = self.plan.instances[event.instance].restart
        if event.state == State.FINISHED.value:
            tracked.result = event.result
            self.display.end_progress(event.instance)
            self.display.line(f"{event.instance}: finished")
            if policy == "always":
                self._schedule_restart(tracked)
        elif event.state == State.ERROR.value:
            tracked.text = event.text
            self.display.line(f"{event.instance}: error: {event.text}")
            if policy != "never":
                self._schedule_restart(tracked)

    def _schedule_restart(self, tracked: Tracked) -> None:
        spec = self.plan.instances[tracked.name]
        if tracked.restarts >= spec.max_restarts:
            self.display.line(f"{tracked.name}: not restarted again"
                              f" ({tracked.restarts} of max_restarts {spec.max_restarts} used)")
            tracked.next_restart = None
            return
        tracked.next_restart = time.monotonic() + spec.backoff * (2 ** tracked.restarts)

    def _restart_due(self, now: float) -> None:
        for tracked in self.tracked.values():
            if tracked.next_restart is None or tracked.next_restart > now:
                continue
            tracked.next_restart = None
            tracked.restarts += 1
            try:
                tracked.state = self.launcher.restart_instance(tracked.name).state
                self.display.line(f"{tracked.name}: restarted ({tracked.restarts}), "
                                  f"{tracked.state}")
            except AdminError as exc:
                self.display.line(f"{tracked.name}: restart failed: {exc}")
                self._schedule_restart(tracked)

    def _check_hosts(self) -> None:
        hosts = self.launcher.hosts
        if self._isolated():
            return
        for node, host in list(hosts.items()):
            if host.alive():
                if node in self.late:
                    self.late.discard(node)
                    self.display.line(f"{node}: its container is heard again")
                continue
            status = host.status()
            if host.adopted_by(status):
                self.handed_over = True  # the launcher leaves the run to its successor
                return
            if (status is not None and status.alive
                    and status.idle < self.launcher.stuck_after):
                if node not in self.late:  # a slow link, or a busy host: not a loss
                    self.late.add(node)
                    self.display.line(
                        f"{node}: {_token_gone(host)}, but its process runs (idle "
                        f"{status.idle:.1f} s): waiting while it makes progress, up to "
                        f"{self.launcher.stuck_after:g} s without")
                continue
            if status is None and self._undecided(node, host):
                continue
            self.undecided.discard(node)
            del hosts[node]
            self.late.discard(node)
            lost = [n for n in self.names if self.plan.instances[n].node == node]
            if status is None:
                self._unreachable(node, host, lost)
                continue
            if status.alive:  # its process is there, silent: stopped (SIGSTOP) or hung
                host.stop(grace=0.5)  # stopped or hung: it will not shut down in order
                what = (f"container stalled: {_token_gone(host)} while its process runs "
                        f"without progress (stopped or hung, idle {status.idle:.1f} s); "
                        "ended it")
                why = f"its container on {node} stalled"
            else:
                what = f"container ended (exit code {status.exit_code}; {_token_gone(host)})"
                why = f"its container on {node} ended"
            self.display.line(f"{node}: {what}; lost {', '.join(lost)}")
            for name in lost:
                self._lose(name, why)
            again = [n for n in lost if self._may_restart(n)]
            if again:
                self._restart_container(node, again)
        for node, gone in list(self.unreachable.items()):
            self._follow_unreachable(node, gone)

    def _undecided(self, node: str, host: Any) -> bool:
        """Whether it may yet be this host that is cut off, not ``node``'s: the other
        nodes' tokens are still there, but no node manager answers. A dead link can keep
        its tokens for up to ``LINGER`` past the lease, and while one host is cut off the
        others' answers can stall for as long, so the verdict waits that long at most."""
        others = [n for n in self.launcher.hosts if n != node]
        silent = host.silent_for() or 0.0
        if not others or silent > LINGER or any(self.launcher.heard(n) for n in others):
            return False
        if node not in self.undecided:
            self.undecided.add(node)
            self.display.line(f"{node}: {_token_gone(host)} and its node manager does not "
                              "answer, nor does any other node's: waiting up to "
                              f"{LINGER:g} s to tell whether it or this host is cut off")
        return True

    def _isolated(self) -> bool:
        """While this host hears no other, nothing is lost: the nodes keep the run for
        the orphan grace, and what they did meanwhile is taken back when they are heard
        again. True while waiting for them."""
        now, grace = time.monotonic(), self.launcher.orphan_grace
        hosts = self.launcher.hosts
        gone = self.isolated
        if gone is None:
            silent = self.launcher.cut_off()
            if not silent:
                return False
            self.isolated = Isolation(now, silent)
            routers = self.launcher.routers_lost()
            where = (f"this host reaches no router of the domain ({', '.join(routers)})"
                     if routers else "it is this host that is cut off from them")
            self.display.line(f"no host of the domain answers ({', '.join(silent)}): {where};"
                              f" their nodes keep the run for {grace:g} s without a "
                              "launcher: waiting for the link")
            return True
        waited = now - gone.since
        back = [node for node in gone.nodes if node in hosts and self.launcher.heard(node)]
        if back and gone.rejoined is None:
            gone.rejoined = now
        if len(back) < len(gone.nodes) and waited <= grace and (
                gone.rejoined is None or now - gone.rejoined <= self.launcher.lease):
            return True
        self.isolated = None
        if back and self.launcher.adopted_away():
            self.handed_over = True  # the launcher leaves the run to its successor
            return True
        states = self.take_back(back)
        if back:
            self.display.line(f"the domain answers again after {waited:.1f} s: "
                              f"{', '.join(back)} taken back ({', '.join(states)})")
        if waited > grace:
            self.display.line(f"still cut off after {waited:.0f} s, past the {grace:g} s that "
                              "the nodes keep a run without its launcher: they end it")
        return False  # the nodes not heard again are followed as any lost node

    def take_back(self, nodes: list[str]) -> list[str]:
        """The instances of ``nodes``, heard again or adopted, as they are now: what they
        did while no launcher heard them (finished, failed) is handled as their events
        would have been. Returns each one's state, for the line that says so."""
        states = []
        for name in (n for n in self.names if self.plan.instances[n].node in nodes):
            try:
                reply = self.launcher.state_of(name)
            except AdminError as exc:
                self._lose(name, f"heard again, but it does not answer: {exc}")
                continue
            if reply.state != self.tracked[name].state:
                self.handle(AdminEvent(instance=name, node=self.plan.instances[name].node,
                                       kind="state", state=reply.state, text=reply.text,
                                       result=reply.result))
            states.append(f"{name} {self.tracked[name].state}")
        return states

    def _may_restart(self, name: str) -> bool:
        spec = self.plan.instances[name]
        return spec.restart != "never" and self.tracked[name].restarts < spec.max_restarts

    def _lose(self, name: str, why: str, state: str = State.ERROR.value) -> None:
        self.tracked[name].state = state
        self.tracked[name].text = why
        self.tracked[name].next_restart = None

    def adoption_window(self) -> float:
        """How long an unreachable node is waited for: its node manager keeps the container
        for the orphan grace after it lost the launcher (a lease after the launcher lost
        it); then a new one starts."""
        return self.launcher.lease + self.launcher.orphan_grace

    def _unreachable(self, node: str, host: Any, lost: list[str]) -> None:
        adopt = all(self._may_restart(n) for n in lost)
        then = (f"waiting up to {self.adoption_window():g} s for it to come back" if adopt
                else "restart: never, so they are in error for good")
        self.display.line(f"{node}: unreachable: {_token_gone(host)} and its node manager does"
                          f" not answer; lost {', '.join(lost)}; {then}")
        for name in lost:
            self._lose(name, f"{node} unreachable", UNREACHABLE if adopt else State.ERROR.value)
        self.unreachable[node] = Unreachable(host, time.monotonic(), lost, adopt)

    def _follow_unreachable(self, node: str, gone: Unreachable) -> None:
        waited = time.monotonic() - gone.since
        if gone.host.alive() and gone.host.adopted_by(gone.host.status()):
            self.handed_over = True  # another launcher took the run while this was away
            return
        if gone.host.alive():  # its container is seen again
            del self.unreachable[node]
            if gone.adopt:
                self._adopt(node, gone, waited)
            else:
                gone.host.stop()
                self.display.line(f"{node}: reachable again after {waited:.1f} s; its container"
                                  " stopped (its instances are not restarted)")
            return
        if not gone.adopt:
            return
        status = gone.host.status(timeout=0.5)
        if gone.host.adopted_by(status):  # ended by the launcher that adopted it
            self.handed_over = True
            return
        if status is not None and not status.alive:  # the manager is back, the container not
            del self.unreachable[node]
            self.display.line(f"{node}: reachable again after {waited:.1f} s without its "
                              "container; starting a new one")
            self._restart_container(node, gone.names)
        elif waited > self.adoption_window():
            gone.adopt = False  # kept: a container that comes back later is stopped
            self.display.line(f"{node}: still unreachable after {waited:.0f} s; its instances "
                              "are in error for good")
            for name in gone.names:
                self._lose(name, f"{node} unreachable for {waited:.0f} s")

    def _adopt(self, node: str, gone: Unreachable, waited: float) -> None:
        states = []
        for name in gone.names:
            self.tracked[name].restarts += 1
            try:
                self.tracked[name].state = self.launcher.state_of(name).state
                self.tracked[name].text = ""
            except AdminError as exc:
                self._lose(name, f"adopted back from {node}, but it does not answer: {exc}")
            states.append(f"{name} {self.tracked[name].state}")
        self.launcher.hosts[node] = gone.host
        self.display.line(f"{node}: reachable again after {waited:.1f} s; its container is "
                          f"adopted back ({', '.join(states)})")

    def _restart_container(self, node: str, names: list[str]) -> None:
        for name in names:
            self.tracked[name].restarts += 1
        try:
            self.launcher.start_host(node, names)
            self.launcher.await_alive(set(names))
            self.launcher.bring_up(names)
            self.display.line(f"{node}: container restarted with {', '.join(names)}")
        except LaunchError as exc:
            self.display.line(f"{node}: restart failed: {exc}")


def _token_gone(host: Any) -> str:
    """When the container's liveliness token went: at once when its session closed, a
    lease after its last word when it fell silent."""
    silent = host.silent_for()
    return ("no word from its container" if silent is None
            else f"its container's token went {silent:.1f} s ago")


def _upstream(plan: Plan) -> dict[str, set[str]]:
    """For each instance, every instance it takes events or calls from, transitively, but
    for those the plan says it can do without (``expendable``)."""
    direct: dict[str, set[str]] = {name: set() for name in plan.instances}
    kept = {name for name, spec in plan.instances.items() if not spec.expendable}
    for source, sinks in plan.events.items():
        for sink in sinks:
            if source.instance in kept:
                direct[sink.instance].add(source.instance)
    for user, provider in plan.facets.items():
        if provider.instance in kept:
            direct[user.instance].add(provider.instance)
    closed: dict[str, set[str]] = {}
    for name in plan.instances:
        seen: set[str] = set()
        pending = list(direct[name])
        while pending:
            other = pending.pop()
            if other not in seen and other != name:
                seen.add(other)
                pending.extend(direct[other])
        closed[name] = seen
    return closed
