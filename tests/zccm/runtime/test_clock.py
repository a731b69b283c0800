"""The deployment clock waits for its slowest follower: a loaded machine slows a run down,
it does not change what the components see."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest
import zenoh

from tests.conftest import PLANS, Processes, wait_for
from zccm.deploy.entries import ClockEntry
from zccm.model.clock import SimClock
from zccm.runtime.lockstep import (
    HOLD,
    Activity,
    ClockDriver,
    ClockFollower,
    Followers,
    LauncherWatch,
    TickPacer,
    missing,
    quiet,
)
from zccm.wire import keys
from zccm.wire.protocol import ClockReached


def idle(t: float, **fields: object) -> ClockReached:
    return ClockReached(t=t, idle=True, **fields)  # type: ignore[arg-type]


def test_followers_hold_the_clock_back_to_the_lead() -> None:
    followers, stop = Followers(lead=0.05), threading.Event()
    assert followers.wait_for(1.0, stop)[0] is False  # nobody follows yet: no wait
    followers.report("station/1", idle(0.9, n=1))
    threading.Timer(0.1, followers.report, ("station/1", idle(0.95, n=2))).start()
    assert followers.wait_for(1.0, stop)[0] is True  # waited for 0.95 = 1.0 - lead
    assert followers.wait_for(1.0, stop)[0] is False


def test_a_busy_follower_holds_the_clock_where_it_went_busy() -> None:
    followers, stop = Followers(lead=0.05), threading.Event()
    followers.report("station/1", ClockReached(t=2.0, idle=False, since=0.5, n=1))
    threading.Timer(0.1, followers.report, ("station/1", idle(2.0, n=2))).start()
    assert followers.wait_for(1.0, stop)[0] is True  # its clock is on, its work is not


def test_a_silent_follower_is_not_waited_for_for_ever() -> None:
    followers, stop = Followers(lead=0.05, patience=0.2), threading.Event()
    followers.report("gone/1", idle(0.1, n=1))
    followers.report("alive/1", idle(5.0, n=1))
    assert followers.wait_for(5.0, stop)[0] is True  # after 0.2 s, without 'gone'
    assert followers.wait_for(5.0, stop)[0] is False  # no wait for the one gone silent
    followers.report("gone/1", idle(0.2, n=2))  # it is back: waited for again
    threading.Timer(0.1, stop.set).start()
    assert followers.wait_for(5.0, stop)[0] is True  # until the stop


def test_a_late_answer_does_not_take_a_follower_back() -> None:
    followers, stop = Followers(lead=0.05), threading.Event()
    followers.report("station/1", idle(1.0, n=5))
    followers.report("station/1", idle(0.1, n=3))  # an older report, arriving late
    assert followers.wait_for(1.0, stop)[0] is False


def test_exact_waits_for_every_delivery_sent_to_be_taken() -> None:
    followers, stop = Followers(lead=0.0), threading.Event()
    followers.report("robot/1", idle(1.0, sent={"station": 3}, n=1))
    followers.report("station/2", idle(1.0, received=1, n=1))
    assert missing({"robot/1": idle(1.0, sent={"station": 3}),
                    "station/2": idle(1.0, received=1)}) == 2
    threading.Timer(0.1, followers.report, ("station/2", idle(1.0, received=3, n=2))).start()
    assert followers.wait_for(1.0, stop)[0] is True
    assert followers.wait_for(1.0, stop)[0] is False


def test_exact_counts_deliveries_lost_once_settled() -> None:
    followers, stop = Followers(lead=0.0, settle=0.2), threading.Event()
    followers.report("robot/1", idle(1.0, sent={"station": 2}, n=1))
    followers.report("station/2", idle(1.0, received=1, n=1))
    began = time.monotonic()
    assert followers.wait_for(1.0, stop)[0] is True  # one never arrives: settled, lost
    assert time.monotonic() - began >= 0.2
    assert followers.wait_for(1.0, stop)[0] is False  # and not waited for again


def test_exact_does_not_wait_for_deliveries_to_a_node_given_up() -> None:
    """A robot's host cut: what the others go on sending it is never taken, and must not
    cost every instant the settle time."""
    followers, stop = Followers(lead=0.0, settle=5.0), threading.Event()
    followers.report("robot/1", idle(1.0, sent={"lost": 4, "station": 1}, n=1))
    followers.report("station/2", idle(1.0, received=1, n=1))
    followers.report("lost/3", idle(0.5, n=1))
    followers.lost("lost/3")
    began = time.monotonic()
    assert followers.wait_for(1.0, stop)[0] is False
    assert time.monotonic() - began < 1.0
    assert missing({"robot/1": idle(1.0, sent={"lost": 4})}, sinks={"robot"}) == 0


def test_after_one_is_given_up_the_others_are_given_longer() -> None:
    """Zenoh holds up the sessions that sent to a lost peer for a few leases: the survivors
    stand meanwhile, and are not given up for it."""
    followers, stop = Followers(lead=0.0, patience=0.2), threading.Event()
    followers.report("robot/1", ClockReached(t=1.0, idle=False, n=1))
    followers.report("lost/2", idle(0.5, n=1))
    followers.lost("lost/2")
    threading.Timer(0.6, followers.report, ("robot/1", idle(1.0, n=2))).start()
    began = time.monotonic()
    assert followers.wait_for(1.0, stop)[0] is True
    assert time.monotonic() - began >= 0.55
    assert followers.listed() == ["robot/1"]  # waited for, not given up after 0.2 s


def test_a_follower_says_it_is_idle_even_when_one_it_waits_to_hear_never_reports(
        session: zenoh.Session) -> None:
    """Exact: a second idle report at an instant waits to hear the others at it; one of them
    cut off must not hold it back for good, or the driver takes this one for stuck too."""
    clock = SimClock()
    activity = Activity(clock)
    follower = ClockFollower(session, "held", "robot", ClockEntry(source="x", lead=0.0),
                             clock, activity)
    heard: list[ClockReached] = []
    subscriber = session.declare_subscriber(
        keys.clock_reached("held", follower.name),
        lambda sample: heard.append(ClockReached.decode(sample.payload.to_bytes())))
    try:
        wait_for(lambda: follower._audience.heard, timeout=10)
        follower.listed = [follower.name, "lost/9"]
        session.put(keys.clock_reached("held", "lost/9"), idle(0.5, n=1).encode()[0])
        wait_for(lambda: "lost/9" in follower._others, timeout=5)  # its last word, at 0.5
        clock.advance(1.0)
        activity.enter()
        activity.leave()  # idle at 1.0 for the first time: said at once
        wait_for(lambda: any(r.t == 1.0 for r in heard), timeout=5)
        heard.clear()
        activity.enter()
        activity.leave(received=1)  # idle again, with news; lost/9 never reported at 1.0
        time.sleep(HOLD / 2)
        assert not heard  # held back for the others to catch up
        wait_for(lambda: len(heard) == 1, timeout=5)
        assert heard[-1].idle and heard[-1].t == 1.0 and heard[-1].received == 1
    finally:
        subscriber.undeclare()
        follower.close()


def test_exact_wakes_the_sleepers_of_an_instant_once_it_is_quiet() -> None:
    followers, stop = Followers(lead=0.0), threading.Event()
    followers.report("station/1", idle(1.0, waking=True, n=1))
    woken: list[bool] = []

    def wake() -> None:
        woken.append(True)
        followers.report("station/1", idle(1.0, next=1.5, n=2))  # the sleeper ran, sleeps on

    assert followers.wait_for(1.0, stop, wake=wake) == (False, 1.5) and woken == [True]
    assert followers.wait_for(1.0, stop, wake=wake) == (False, 1.5)


def test_quiet_means_idle_at_the_instant_with_all_taken() -> None:
    reports = {"a/1": idle(1.0, sent={"b": 1}), "b/2": idle(1.0, received=1)}
    assert quiet(reports, 1.0)
    assert not quiet(reports, 1.01)
    assert not quiet({**reports, "b/2": idle(1.0)}, 1.0)
    assert not quiet({**reports, "a/1": ClockReached(t=1.0, idle=False)}, 1.0)


def test_the_pacer_publishes_no_tick_beyond_the_lead() -> None:
    followers, stop = Followers(lead=0.03), threading.Event()
    followers.report("slow/1", idle(0.0, n=1))
    published: list[float] = []
    pacer = TickPacer(0.01, rate=1000, followers=followers)
    thread = threading.Thread(target=pacer.run, args=(published.append, stop))
    thread.start()
    threading.Timer(0.3, stop.set).start()
    thread.join()
    assert published and max(published) <= 0.03 + 1e-9


def test_exact_jumps_to_the_next_instant_anything_is_due_on_the_same_floats() -> None:
    followers, stop = Followers(lead=0.0), threading.Event()
    followers.expect("a/1")
    published: list[float] = []

    def publish(t: float, wake: bool = False) -> None:
        published.append(t)
        if t > 0.3:
            stop.set()
        followers.report("a/1", idle(t, next=0.257, n=len(published)))

    followers.report("a/1", idle(0.0, next=0.257, n=0))
    TickPacer(0.01, rate=None, followers=followers).run(publish, stop)
    stepped = 0.0
    for _ in range(26):  # the float the clock reaches adding its steps one by one
        stepped += 0.01
    assert published[0] == stepped  # the first step at or after 0.257, in one tick
    assert len(published) <= 8  # then a step per tick: 0.257 stays the next due


class CountedStop(threading.Event):
    """A stop flag that counts the pacer's waits on it: its only way to wait for the wall."""

    waits = 0

    def wait(self, timeout: float | None = None) -> bool:
        self.waits += 1
        return super().wait(timeout)


def test_rate_max_never_waits_for_the_wall() -> None:
    published: list[float] = []
    for rate, stop in ((None, CountedStop()), (1000.0, CountedStop())):
        def publish(t: float, stop: CountedStop = stop) -> None:
            published.append(t)
            if len(published) % 200 == 0:
                stop.set()

        TickPacer(0.01, rate=rate).run(publish, stop)
        if rate is None:
            assert stop.waits == 0
        else:
            assert stop.waits > 0  # paced, the same loop does wait
    assert len(published) == 400


def test_a_pacer_refuses_a_rate_that_is_not_positive() -> None:
    with pytest.raises(ValueError, match="positive"):
        TickPacer(0.01, rate=0.0)


def test_sim_clock_runs_callbacks_due_and_knows_what_is_next() -> None:
    clock = SimClock()
    ran: list[float] = []
    clock.call_at(0.5, lambda: ran.append(clock.now()))
    cancelled = clock.call_at(0.3, lambda: ran.append(-1.0))
    clock.cancel(cancelled)
    assert clock.next_due() == 0.5
    clock.advance(0.4)
    assert ran == []
    clock.advance(0.6)
    assert ran == [0.6] and clock.next_due() == float("inf")
    clock.advance(0.2)  # never back
    assert clock.now() == 0.6


def test_a_tick_counts_as_work_until_what_it_woke_waits_again() -> None:
    clock = SimClock()
    activity = Activity(clock)
    clock.busy = activity
    idles: list[float] = []
    activity.on_idle = lambda: idles.append(clock.now())
    stop, passed = threading.Event(), threading.Event()

    def sleeper() -> None:
        clock.wait_until(1.0, stop)
        passed.set()
        assert activity.busy >= 1  # woken, it is work in hand
        clock.wait_until(2.0, stop)

    thread = threading.Thread(target=sleeper)
    thread.start()
    deadline = time.monotonic() + 5
    while clock.next_due() != 1.0 and time.monotonic() < deadline:
        time.sleep(0.01)
    clock.advance(1.0)
    assert passed.wait(5)
    while clock.next_due() != 2.0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert activity.busy == 0 and idles and idles[-1] == 1.0
    stop.set()
    clock.wake()
    thread.join(5)


def test_sleepers_last_leaves_a_sleeper_asleep_until_its_instant_is_done() -> None:
    clock = SimClock(sleepers_last=True)
    stop, passed = threading.Event(), threading.Event()
    thread = threading.Thread(target=lambda: (clock.wait_until(1.0, stop), passed.set()))
    thread.start()
    deadline = time.monotonic() + 5
    while clock.next_due() != 1.0 and time.monotonic() < deadline:
        time.sleep(0.01)
    clock.advance(1.0)
    assert clock.sleepers_due() and not passed.wait(0.2)
    clock.wake_due()
    assert passed.wait(5) and not clock.sleepers_due()
    thread.join(5)


def test_containers_that_go_after_the_clock_stopped_are_not_taken_for_lost(
        sessions: tuple[zenoh.Session, zenoh.Session], caplog: pytest.LogCaptureFixture) -> None:
    """A run's containers end one by one after its clock is stopped: not a loss to warn of."""
    clock_side, containers_side = sessions
    gone_early, gone_at_the_end = (
        containers_side.liveliness().declare_token(keys.container_alive("demo", node, "7"))
        for node in ("robot", "station"))
    driver = ClockDriver(clock_side, "demo", ClockEntry(source="t", rate=None, lead=0))
    driver.start(["robot/7", "station/7"])
    try:
        with caplog.at_level("WARNING", logger="zccm.lockstep"):
            time.sleep(0.5)  # its liveliness subscriber declared
            gone_early.undeclare()
            wait_for(lambda: "going on without robot/7" in caplog.text, timeout=10)
            driver.stop.set()
            gone_at_the_end.undeclare()
            time.sleep(0.5)
    finally:
        driver.close()
    assert "station/7" not in caplog.text, caplog.text


def test_a_slow_consumer_slows_the_clock_instead_of_falling_behind(procs: Processes,
                                                                    tmp_path: Path) -> None:
    """Ticker at 100 Hz of a clock at 20x wall speed; its consumer handles 500 events/s."""
    ages = {}
    for lead in ("0", "0.05", "null"):
        out = tmp_path / lead
        result = procs.run("launch", str(PLANS / "lockstep.yaml"), "--out", str(out),
                           "--duration", "3", "--set", f"clock.lead={lead}")
        assert result.returncode == 0, result.stderr[-2000:]
        ages[lead] = json.loads((out / "straggler.json").read_text())
    assert len(ages["0"]) > 100 and max(ages["0"]) == 0.0  # exact: seen at its instant
    held = sorted(ages["0.05"])
    assert len(held) > 200
    # the lead, and what was in flight between processes when the clock moved on
    assert held[len(held) // 2] <= 0.05 and held[-1] < 0.5
    assert max(ages["null"]) > 1.0  # free-running, the backlog grows by seconds


def test_simulated_time_holds_while_no_launcher_of_the_run_is_seen(
        sessions: tuple[zenoh.Session, zenoh.Session]) -> None:
    """Its launcher records the run and may come back: the clock waits for it, once seen."""
    clock_side, launcher_side = sessions
    watch, stop = LauncherWatch(clock_side, "demo"), threading.Event()
    try:
        watch.hold(0.0, stop)  # never claimed (a container of a test): no wait
        claim = launcher_side.liveliness().declare_token(keys.launch_claim("demo", "robot", "1"))
        wait_for(lambda: watch._present, timeout=30)
        watch.hold(1.0, stop)
        claim.undeclare()
        wait_for(lambda: not watch._present, timeout=30)
        held = threading.Thread(target=watch.hold, args=(2.0, stop), daemon=True)
        held.start()
        time.sleep(0.5)
        assert held.is_alive()  # simulated time stands at 2.0
        claim = launcher_side.liveliness().declare_token(keys.launch_claim("demo", "robot", "2"))
        held.join(timeout=30)
        assert not held.is_alive()
        claim.undeclare()
    finally:
        stop.set()
        watch.undeclare()
