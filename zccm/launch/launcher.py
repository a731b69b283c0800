"""`zccm launch`: start a plan's containers, bring its instances up, shut them down.

The launcher is the plan's execution manager. It starts one container per logical node
(through that node's manager when one is running, as a child process otherwise),
configures and activates the instances in dependency order, starts the deployment clock
once every instance of the plan is active, hands over to the supervisor (zccm/launch/supervisor.py)
until the run is over, then passivates and removes everything and ends every container it
started.

With ``adopt`` it starts nothing: it takes over a live run whose launcher is gone (cut off,
or killed), from the node managers that keep it for the domain's operator grace, and ends it
as its own. A launcher that comes back to a run adopted meanwhile leaves it to its successor.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import zenoh

from zccm.deploy.domain import Domain, NodeEntry, endpoint_host, join, open_session, unlinked
from zccm.deploy.plan import Plan
from zccm.errors import AdminError, DecodeError, LaunchError, ZccmError
from zccm.launch.claims import (
    MachineClaim,
    claim,
    has_launcher,
    holder_of_claim,
    take_on_machine,
)
from zccm.launch.console import Display
from zccm.launch.hosts import ContainerWatch, LocalHost, RemoteHost
from zccm.launch.outcome import (
    outcome_file,
    summary_lines,
    unsuccessful_results,
    write_outcome,
)
from zccm.launch.supervisor import Supervisor, Tracked
from zccm.model.lifecycle import LIVE_STATES, State
from zccm.model.message import Message
from zccm.wire import keys, protocol
from zccm.wire.admin import live_instances
from zccm.wire.protocol import AdminEvent, Assignment, ClockCommand, CountersReply, StateReply

if TYPE_CHECKING:
    from zccm.data.recording import Recorder
    from zccm.data.view import LiveView

BRING_UP_LIMIT = 86400.0  # s: a bring-up request waits while its container is alive
SHUTDOWN_LEASES = 3  # a shutdown request waits while its container lives, up to this many leases
M = TypeVar("M", bound=Message)


class Launcher:
    """The run of one plan (or of some of its nodes): claims the nodes, starts their
    containers, brings the instances up in order, starts the clock, hands the run to the
    supervisor, and shuts everything down when it is over."""

    def __init__(self, plan: Plan, domain: Domain, out_dir: Path, *,
                 nodes: list[str] | None = None,
                 duration: float | None = None, display: Display | None = None,
                 record: Callable[[zenoh.Session], Recorder] | None = None,
                 replaced: set[str] | None = None,
                 on_active: Callable[[Launcher], None] | None = None,
                 view: Callable[[zenoh.Session], LiveView] | None = None,
                 adopt: bool = False) -> None:
        """``record`` makes the recorder that runs from before the first message to the end,
        ``view`` the live view that serves it for as long;
        ``replaced`` instances are not started (a replay stands in for them) and
        ``on_active`` is called once the rest is active and the clock started."""
        self.plan = plan
        self.domain = domain
        self.lease = domain.lease
        self.stuck_after = domain.stuck_after  # a container coming up with no progress
        self.orphan_grace = domain.orphan_grace  # the nodes keep a run without its launcher
        self.out_dir = out_dir
        self.nodes = nodes or plan.nodes
        unknown = set(self.nodes) - set(plan.nodes)
        if unknown:
            raise LaunchError(f"plan {plan.name} has no node {', '.join(sorted(unknown))}"
                              f" (nodes: {', '.join(plan.nodes)})")
        self.duration = duration
        self.display = display or Display()
        self.replaced = replaced or set()
        unknown = self.replaced - set(plan.instances)
        if unknown:
            raise LaunchError(f"plan {plan.name} has no instance {', '.join(sorted(unknown))}")
        self.record, self.on_active, self.view = record, on_active, view
        self.adopt = adopt
        self.adopted = False  # every container adopted: the run is this launcher's to end
        self.recorder: Recorder | None = None
        self.viewer: LiveView | None = None
        self.names = [n for n in plan.start_order() if plan.instances[n].node in self.nodes
                      and n not in self.replaced]
        self.supervisor = Supervisor(plan, self.names, self, self.display)
        self.tracked = self.supervisor.tracked
        self.hosts: dict[str, LocalHost | RemoteHost] = {}
        self.remote_nodes: set[str] = set()  # started by a node manager: never here instead
        self.claim_id = ""
        self.machine_claim = MachineClaim()
        self.watch: ContainerWatch | None = None
        self.stop = threading.Event()
        self.hurry = threading.Event()  # a second stop while shutting down: do not wait
        self.shutting_down = False
        self.interrupted = False
        self.session: zenoh.Session | None = None

    # -- the whole run -------------------------------------------------------------------
    def run(self) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        outcome_file(self.out_dir, self.plan, self.nodes)  # refused now, not after the run
        self.machine_claim = take_on_machine(self.domain, self.plan, self.nodes,
                                             adopting=self.adopt)
        try:
            self.session = open_session(self.domain)
        except ZccmError:
            self.machine_claim.release()
            raise
        try:
            self._join()
            self.claim_id, self._claims = claim(self.session, self.plan, self.nodes,
                                                patience=self.lease, adopting=self.adopt)
        except LaunchError:
            self.session.close()
            self.machine_claim.release()
            raise
        self.watch = ContainerWatch(self.session, self.plan.name)
        try:  # the view first: a port in use must not leave a recording begun
            if self.view is not None:
                self.viewer = self.view(self.session)
                self.display.line(f"live view: ws://127.0.0.1:{self.viewer.port} (Foxglove)")
            if self.record is not None:
                self.recorder = self.record(self.session)
                # from the start of every sender, unless some of the run is already going
                self.recorder.start(from_start=not (self.adopt or self.replaced or set(
                    self.plan.nodes) - set(self.nodes)))
        except ZccmError:
            if self.viewer is not None:
                self.viewer.close()
            self.session.close()
            self.machine_claim.release()
            raise
        subscriber = self.session.declare_subscriber(
            keys.admin_events(self.plan.name), self._on_event)
        started = time.monotonic()
        try:
            if self.adopt:
                self._adopt_hosts()
                self.await_alive(set(self.names))
                states = self.supervisor.take_back(list(self.hosts))
                self.adopted = True
                self.display.line(f"{self.plan.name}: adopted {len(self.names)} instances on "
                                  f"{', '.join(n for n in self.nodes if n in self.hosts)} "
                                  f"({', '.join(states)})")
            else:
                self._start_hosts()
                self.await_alive(set(self.names))
                self.bring_up(self.names)
                self.display.line(f"{self.plan.name}: {len(self.names)} instances active on "
                                  f"{', '.join(self.nodes)} in "
                                  f"{time.monotonic() - started:.2f} s")
                self._start_clock()
            if self.on_active is not None:
                self.on_active(self)
            self.supervisor.run(self.duration, self.stop)
        except LaunchError as exc:
            self.display.line(f"error: {exc}")
            error = str(exc)
        else:
            error = ""
        successor = self.adopted_away()
        if successor:  # the run goes on under the launcher that adopted it
            error = f"the run was adopted while this host was cut off: {successor}"
            self.display.line(f"{self.plan.name}: {error}; leaving it to that launcher")
        elif self.adopt and not self.adopted:  # not this launcher's run: left as it was
            self.display.line(f"{self.plan.name}: not adopted; the run is left running (a "
                              "new --adopt can take it over within the domain's operator "
                              "grace, after which its node managers end it)")
        else:
            self._shutdown()
        self._end_session(subscriber)
        if error:  # stopped by Ctrl-C or SIGTERM while coming up: still 130, as any stop
            code, reason = (130 if self.interrupted else 1), error
        else:
            for line in summary_lines(self.plan, self.names, self.tracked):
                self.display.line(line)
            failed = [t for t in self.tracked.values() if t.state == State.ERROR.value
                      and not self.plan.instances[t.name].expendable]
            spared = sorted(t.name for t in self.tracked.values()
                            if t.state == State.ERROR.value
                            and self.plan.instances[t.name].expendable)
            if spared:
                self.display.line(f"lost, expendable: {', '.join(spared)} (the run went on"
                                  " without them)")
            recording_failed = self.recorder is not None and bool(self.recorder.stats.failure)
            reason = self.supervisor.reason
            unsuccessful = unsuccessful_results(self.tracked)
            if unsuccessful and not self.interrupted:
                reason = reason or f"{', '.join(unsuccessful)}: the result says the run failed"
                self.display.line(f"error: {reason} (success false)")
            code = 130 if self.interrupted else (
                1 if failed or recording_failed or unsuccessful else 0)
        write_outcome(self.out_dir, self.plan, self.nodes, self.tracked, code=code,
                      seconds=time.monotonic() - started, interrupted=self.interrupted,
                      reason=reason)
        return code

    def _end_session(self, subscriber: zenoh.Subscriber[Any]) -> None:
        subscriber.undeclare()
        if self.watch is not None:
            self.watch.close()
        if self.recorder is not None:
            stats = self.recorder.stop()
            for line in stats.summary():
                self.display.line(line)
        if self.viewer is not None:
            self.viewer.close()
        assert self.session is not None
        self.session.close()
        self.machine_claim.release()

    def _join(self) -> None:
        assert self.session is not None
        missing = join(self.session, self.domain)
        if missing:
            self.display.line(f"warning: {unlinked(missing, self.stuck_after)}")

    def _on_signal(self, *_: Any) -> None:
        if self.shutting_down:
            self.hurry.set()
        self.interrupted = True
        self.stop.set()

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            self.supervisor.events.put(AdminEvent.decode(sample.payload.to_bytes()))
        except DecodeError:  # an event we cannot read is not a reason to stop supervising
            return

    # -- starting ------------------------------------------------------------------------
    def assignment(self, node: str, instances: list[str] | None = None) -> Assignment:
        part = self.plan.part(node, instances=instances, absent=self.replaced)
        return Assignment(node=node, part=part.model_dump(mode="json"),
                          search_path=str(self.plan.source.parent.resolve()),
                          domain=self.domain.model_dump(), out_dir=str(self.out_dir.resolve()),
                          launcher=keys.launch_claim(self.plan.name, node, self.claim_id))

    def _start_hosts(self) -> None:
        assert self.session is not None
        for node in self.nodes:
            hosted = [n for n in self.names if self.plan.instances[n].node == node]
            if hosted:
                self.start_host(node, hosted if self.replaced else None)

    def _adopt_hosts(self) -> None:
        """Find each node's container of the run and have its node manager hold it for
        this launcher: all of them, or none (a node with nothing left says why)."""
        assert self.session is not None and self.watch is not None
        found: dict[str, str] = {}
        hosting = {self.plan.instances[n].node for n in self.names}
        for node in (n for n in self.nodes if n in hosting):
            try:
                runs = RemoteHost.runs(self.session, node, timeout=self.lease)
            except AdminError as exc:
                raise LaunchError(f"cannot adopt {self.plan.name}: the node manager of {node}"
                                  f" does not answer ({exc})") from None
            live = sorted((c for c in runs.running
                           if c.deployment == self.plan.name and c.alive),
                          key=lambda c: c.started)
            if live and live[-1].launcher_seen and live[-1].launcher:
                _, other = keys.parse_launch_claim(live[-1].launcher)
                raise LaunchError(has_launcher(self.plan.name, node, holder_of_claim(other)))
            if live:
                found[node] = live[-1].handle
                continue
            ended = [e for e in runs.ended if e.deployment == self.plan.name]
            why = (f"its node manager ended it at "
                   f"{time.strftime('%H:%M:%S', time.localtime(ended[-1].at))}: "
                   f"{ended[-1].reason}" if ended else
                   "its node manager runs no container of it (a container its launcher "
                   "started itself, with no node manager, ends with that launcher)")
            raise LaunchError(f"nothing to adopt of {self.plan.name} on node {node}: {why}")
        for node, handle in found.items():
            host = RemoteHost(self.session, node, self.watch)
            try:
                host.adopt(handle, keys.launch_claim(self.plan.name, node, self.claim_id),
                           timeout=self.lease)
            except AdminError as exc:
                raise LaunchError(f"cannot adopt node {node}: {exc}") from None
            self.remote_nodes.add(node)
            self.hosts[node] = host
            self.display.line(f"{node}: container {handle} adopted from its node manager")

    def adopted_away(self) -> str:
        """Who holds this run's containers now, if another launcher adopted them (asked
        of their node managers; empty when this launcher still holds them all)."""
        lost = {node: gone.host for node, gone in self.supervisor.unreachable.items()}
        for node, host in {**self.hosts, **lost}.items():
            if taken := host.adopted_by(host.status()):
                return f"node {node} is {taken}"
        return ""

    def start_host(self, node: str, instances: list[str] | None = None) -> None:
        assert self.session is not None and self.watch is not None
        placed_here = self.domain.is_here(node)
        # a node placed elsewhere, or once started by a node manager, has only its node
        # manager: wait for it as long as a slow link may take to come up
        here = placed_here and node not in self.remote_nodes
        wait = self.domain.lease
        if (RemoteHost.answers(self.session, node, timeout=wait) if here
                else RemoteHost.available(self.session, node, wait)):
            host: LocalHost | RemoteHost = RemoteHost(self.session, node, self.watch)
            self.remote_nodes.add(node)
            self.display.line(f"{node}: started by its node manager")
        elif node in self.remote_nodes:
            raise LaunchError(f"the node manager of {node} does not answer (waited {wait:g} s)")
        elif not placed_here:
            raise LaunchError(f"node {node}: no node manager answered within {wait:g} s, and "
                              f"its address ({', '.join(self.domain.nodes[node].listen)}) is "
                              f"not on this machine: run `zccm node {node} --domain FILE` on "
                              "its host")
        else:
            host = LocalHost(node, self.display.line, watch=self.watch)
        try:
            host.start(self.assignment(node, instances))
        except (AdminError, OSError) as exc:
            raise LaunchError(f"cannot start node {node}: {exc}") from None
        self.hosts[node] = host

    def await_alive(self, names: set[str]) -> None:
        """Wait until ``names`` are alive and their containers done declaring what they
        serve (their tokens), for as long as those containers make progress
        (hosts.py); give up on one that ended, or that made none for the lease, naming the
        phase it stopped in."""
        assert self.session is not None
        silent_since: dict[str, float] = {}
        next_check = time.monotonic()
        node_of = {n: self.plan.instances[n].node for n in names}
        while True:
            alive = {i.instance for i in live_instances(
                self.session, deployment=self.plan.name, timeout=self.lease)}
            seen = {node for node in set(node_of.values()) if self._container_seen(node)}
            coming = {n for n in names if n not in alive or node_of[n] not in seen}
            if not coming:
                return
            if self.stop.is_set():
                raise LaunchError(f"stopped while instances came up: {', '.join(sorted(coming))}")
            if time.monotonic() >= next_check:
                for node in sorted({node_of[n] for n in coming}):
                    missing = sorted(n for n in coming if node_of[n] == node)
                    self._follow_coming_up(node, ", ".join(missing), silent_since)
                next_check = time.monotonic() + 0.5
            time.sleep(0.05)

    def heard(self, node: str) -> bool:
        """Whether the container of ``node`` is heard now: its token is there, and, where
        a node manager runs it, that answers (a token can outlive a dead link)."""
        host = self.hosts[node]
        if not host.alive() or host.silent_for() is not None:
            return False
        return node not in self.remote_nodes or host.status() is not None

    def cut_off(self) -> list[str]:
        """The nodes elsewhere, if it is this host that the others do not hear (else
        none): its session has no link left to any other process, or, where it has
        containers of its own, every token of the nodes elsewhere went and those are on
        more than one host (an address each, or a node that listens nowhere). Tokens alone
        do not tell: one can outlive its link by more than the lease."""
        remote = sorted(n for n in self.remote_nodes if n in self.hosts)
        if not remote:
            return []
        assert self.session is not None
        if not (list(self.session.info.peers_zid()) or list(self.session.info.routers_zid())):
            return remote
        if len(remote) == len(self.hosts) or any(self.hosts[n].silent_for() is None
                                                 for n in remote):
            return []
        places = {endpoint_host(ep) for n in remote if n in self.domain.nodes
                  for ep in self.domain.nodes[n].listen}
        places |= {n for n in remote if not self.domain.nodes.get(n, NodeEntry()).listen}
        return remote if len(places) > 1 else []

    def routers_lost(self) -> list[str]:
        """The domain's routers, if this session has a link to none of them (a client
        has nothing else)."""
        assert self.session is not None
        if not self.domain.router or list(self.session.info.routers_zid()):
            return []
        return list(self.domain.router)

    def _container_seen(self, node: str) -> bool:
        """Whether the container of ``node`` declared its token, the last thing it does:
        its instances answer before it is done, the clock's control after them."""
        assert self.watch is not None
        return self.watch.present(node, self.hosts[node].pid)

    def _follow_coming_up(self, node: str, missing: str, silent_since: dict[str, float]) -> None:
        status = self.hosts[node].status(timeout=1.0)
        if status is None:  # a node manager that does not answer
            since = silent_since.setdefault(node, time.monotonic())
            if time.monotonic() - since > self.stuck_after:
                raise LaunchError(f"instances never came up: the node manager of {node} "
                                  f"stopped answering for {self.stuck_after:g} s: {missing}")
            return
        silent_since.pop(node, None)
        if not status.alive:
            raise LaunchError(f"instances never came up: the container of {node} exited "
                              f"(exit code {status.exit_code}) while {status.phase}: {missing}")
        if status.idle > self.stuck_after:
            what = ("is ready, but its instances are not seen from here"
                    if status.phase == "ready" else
                    f"made no progress while {status.phase} (stopped or hung?)")
            raise LaunchError(f"instances never came up: the container of {node} {what}"
                              f" for {status.idle:.0f} s: {missing}")

    def _admin(self, name: str, op: str, reply: type[M], *,
               limit: float = BRING_UP_LIMIT) -> M:
        """Ask an instance of this launch, for as long as its container is alive (up to
        ``limit``), saying so each lease the answer is late."""
        assert self.session is not None
        return protocol.ask(self.session, keys.admin(self.plan.name, name, op), reply,
                            timeout=limit, alive=self._waiting(name, op))

    def _waiting(self, name: str, op: str) -> Callable[[], bool]:
        """Whether a request to ``name`` is worth waiting for still: its container is
        alive, and nobody asked to stop (to stop at once, once shutting down)."""
        host = self.hosts.get(self.plan.instances[name].node)
        started, said = time.monotonic(), [0]
        give_up = self.hurry if self.shutting_down else self.stop

        def waiting() -> bool:
            waited = time.monotonic() - started
            if waited > (said[0] + 1) * self.lease:
                said[0] += 1
                self.display.line(f"{name}: {op}: no answer yet after {waited:.0f} s, its "
                                  "container alive; waiting (Ctrl-C to stop)")
            return host is not None and host.alive() and not give_up.is_set()

        return waiting

    def bring_up(self, names: list[str]) -> None:
        for op in ("configure", "activate"):
            for name in names:
                try:
                    self.tracked[name].state = self._admin(name, op, StateReply).state
                except AdminError as exc:
                    raise LaunchError(f"{name}: {op} failed: {exc}") from None

    def restart_instance(self, name: str) -> StateReply:
        return self._admin(name, "restart", StateReply)

    def state_of(self, name: str) -> StateReply:
        return self._admin(name, "state", StateReply, limit=self.lease)

    def _clock(self, action: str, limit: float, followers: list[str] | None = None) -> None:
        assert self.session is not None and self.plan.clock is not None
        protocol.ask(self.session, keys.clock_control(self.plan.name), protocol.Ack,
                     request=ClockCommand(action=action, followers=followers), timeout=limit,
                     alive=self._waiting(self.plan.clock.source, f"clock {action}"))

    def _start_clock(self) -> None:
        clock = self.plan.clock
        if clock is None or clock.source not in self.tracked:
            return
        others = [n for n in self.plan.instances if n not in self.tracked
                  and n not in self.replaced]
        if others:
            self.display.line(f"clock waits for instances on other nodes: {', '.join(others)}")
            while not self.stop.is_set() and not self._all_live(others):
                time.sleep(0.1)
        # the clock waits for the containers started here; with other launchers' parts
        # of the plan, for those that answer when it starts
        followers = None if others else [f"{node}/{host.pid}"
                                         for node, host in self.hosts.items()]
        try:
            self._clock("start", BRING_UP_LIMIT, followers=followers)
        except AdminError as exc:  # started by someone else first, or its source is gone
            raise LaunchError(f"cannot start the clock of {self.plan.name}: {exc}") from None
        pace = "as fast as it goes" if clock.rate is None else f"{clock.rate:g}x wall time"
        lockstep = ("free-running" if clock.lead is None else "exact lockstep"
                    if clock.lead == 0 else f"lockstep within {clock.lead:g} s")
        self.display.line(f"{self.plan.name}: simulated time runs, {pace}, in steps of "
                          f"{clock.step:g} s, {lockstep}")

    def _all_live(self, names: list[str]) -> bool:
        """Whether instances on other launchers' nodes are live (asked again and again)."""
        assert self.session is not None
        for name in names:
            try:
                if protocol.ask(self.session, keys.admin(self.plan.name, name, "state"),
                                StateReply, timeout=1.0).state not in LIVE_STATES:
                    return False
            except AdminError:
                return False
        return True

    # -- stopping ------------------------------------------------------------------------
    def _shutdown(self) -> None:
        """Stop the clock, passivate in reverse start order, then remove.

        With simulated time stopped first, nothing periodic runs while the instances go
        passive one by one; the summary keeps the states seen before shutdown. An instance
        that does not answer is said so and asked nothing more (its container is ended with
        the rest), so a stuck one costs one timeout, not one per request.
        """
        self.shutting_down = True
        if self.plan.clock is not None and self.plan.clock.source in self.tracked:
            self._shutdown_step("clock", lambda: self._clock("stop", self.lease))
        reachable = [n for n in self.names  # a lost container's instances are asked nothing
                     if self.plan.instances[n].node not in self.supervisor.unreachable
                     and self.plan.instances[n].node in self.hosts]
        silent: set[str] = set()
        for name in reversed(reachable):
            if self.tracked[name].state in LIVE_STATES and not self._shutdown_step(
                    name, partial(self._admin, name, "passivate", StateReply,
                                  limit=SHUTDOWN_LEASES * self.lease)):
                silent.add(name)
        for name in reachable:
            if name in silent:
                continue
            tracked = self.tracked[name]

            def collect(n: str = name, t: Tracked = tracked) -> None:
                t.counters = self._admin(n, "counters", CountersReply,
                                         limit=self.lease).counters
                self._admin(n, "remove", StateReply, limit=SHUTDOWN_LEASES * self.lease)

            self._shutdown_step(name, collect)
        for host in self.hosts.values():
            host.stop()

    def _shutdown_step(self, what: str, step: Callable[[], object]) -> bool:
        try:
            step()
            return True
        except AdminError as exc:
            self.display.line(f"shutdown: {what}: {exc}")
            return False
