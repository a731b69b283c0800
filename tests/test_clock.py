"""The deployment clock waits for its slowest follower: a loaded machine slows a run down,
it does not change what the components see."""

from __future__ import annotations

import json
import threading
from pathlib import Path

from zccm.lockstep import Followers, TickPacer

from .conftest import PLANS, Processes


def test_followers_hold_the_clock_back_to_the_lead() -> None:
    followers, stop = Followers(lead=0.05), threading.Event()
    assert followers.wait_for(1.0, stop) is False  # nobody follows yet: no wait
    followers.report("station", 0.9)
    threading.Timer(0.1, followers.report, ("station", 0.95)).start()
    assert followers.wait_for(1.0, stop) is True  # waited for 0.95 = 1.0 - lead
    assert followers.wait_for(1.0, stop) is False


def test_a_silent_follower_is_not_waited_for_for_ever() -> None:
    followers, stop = Followers(lead=0.05, patience=0.2), threading.Event()
    followers.report("gone", 0.1)
    followers.report("alive", 5.0)
    assert followers.wait_for(5.0, stop) is True  # after 0.2 s, without 'gone'
    assert followers.wait_for(5.0, stop) is False  # no wait for the one gone silent
    followers.report("gone", 0.2)  # it is back: waited for again
    threading.Timer(0.1, stop.set).start()
    assert followers.wait_for(5.0, stop) is True  # until the stop


def test_the_pacer_publishes_no_tick_beyond_the_lead() -> None:
    followers, stop = Followers(lead=0.03), threading.Event()
    followers.report("slow", 0.0)
    published: list[float] = []
    pacer = TickPacer(0.01, rate=1000, followers=followers)
    thread = threading.Thread(target=pacer.run, args=(published.append, stop))
    thread.start()
    threading.Timer(0.3, stop.set).start()
    thread.join()
    assert published and max(published) <= 0.03 + 1e-9


def test_a_slow_consumer_slows_the_clock_instead_of_falling_behind(procs: Processes,
                                                                    tmp_path: Path) -> None:
    """Ticker at 100 Hz of a clock at 20x wall speed; its consumer handles 500 events/s."""
    ages = {}
    for lead in ("0.05", "null"):
        out = tmp_path / lead
        result = procs.run("launch", str(PLANS / "lockstep.yaml"), "--out", str(out),
                           "--duration", "3", "--set", f"clock.lead={lead}")
        assert result.returncode == 0, result.stderr[-2000:]
        ages[lead] = json.loads((out / "straggler.json").read_text())
    held = sorted(ages["0.05"])
    assert len(held) > 200
    # the lead, and what was in flight between processes when the clock moved on
    assert held[len(held) // 2] <= 0.05 and held[-1] < 0.5
    assert max(ages["null"]) > 1.0  # free-running, the backlog grows by seconds
