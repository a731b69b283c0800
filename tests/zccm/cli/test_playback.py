"""A replay's controls and an export's progress: pause, resume and step from the player's
own gate, the keyboard of a terminal and the domain; the lines that say how far it is."""

from __future__ import annotations

import json
import os
import pty
import threading
import time
from pathlib import Path

import pytest
import zenoh

from tests.conftest import ROOT, InProcess, Processes, wait_for
from zccm.cli import playback
from zccm.data.replay import PlayControl, Player, player_name, serve_control
from zccm.errors import AdminError
from zccm.wire import keys, protocol
from zccm.wire.protocol import REPLAY_OPS, ReplayStatus

OLD = ROOT / "tests" / "data" / "recorded_v0_1.mcap"  # 4.2 s of a camera run
ODOMETRY = ["odometry/estimate"]  # 599 messages


def _playing(session: zenoh.Session, control: PlayControl, rate: float = 0.0
             ) -> tuple[Player, threading.Thread]:
    player = Player(session, OLD, rate=rate, topics=ODOMETRY, control=control)
    thread = threading.Thread(target=player.run, daemon=True)
    thread.start()
    return player, thread


def test_paused_nothing_goes_out_and_each_step_lets_one_message_out(
        session: zenoh.Session) -> None:
    control = PlayControl(paused=True)
    player, thread = _playing(session, control)
    time.sleep(0.3)
    assert player.stats.published == 0
    for expected in (1, 2, 3):
        control.step()
        wait_for(lambda n=expected: player.stats.published == n, timeout=10)
    time.sleep(0.2)
    assert player.stats.published == 3 and control.paused
    control.resume()
    thread.join(30)
    assert player.stats.published == 599


def test_a_pause_holds_the_recorded_pace_back_by_the_time_paused(
        session: zenoh.Session) -> None:
    """At 1x the odometry's 3.05 s take 3.05 s plus the pause, not a burst after it."""
    control = PlayControl()
    started = time.perf_counter()
    player, thread = _playing(session, control, rate=1.0)
    wait_for(lambda: player.stats.published > 100, timeout=10)
    control.pause()
    time.sleep(0.2)
    held = player.stats.published
    time.sleep(1.0)
    assert player.stats.published == held  # paused, also in the middle of a wait
    control.resume()
    thread.join(30)
    assert player.stats.published == 599
    assert time.perf_counter() - started > 3.0 + 1.0
    assert sorted(player.stats.errors_ms)[len(player.stats.errors_ms) // 2] < 50  # no burst


def test_the_domain_controls_a_player_by_its_name(session: zenoh.Session) -> None:
    control = PlayControl()
    name = player_name()
    served = serve_control(session, control, name, lambda: ("run.mcap", 1.25, 7))
    try:
        def ask(op: str) -> ReplayStatus:
            return protocol.ask(session, keys.replay_control(name, op), ReplayStatus)

        assert ask("pause") == ReplayStatus(player=name, paused=True, file="run.mcap",
                                            offset_s=1.25, published=7)
        assert ask("toggle").paused is False
        assert ask("step").paused is True
        with pytest.raises(AdminError, match="UnknownOp: no replay op 'rewind'"):
            ask("rewind")
        [refused] = list(session.get(keys.replay_control("*", "pause"), timeout=5))
        assert "NotOneKey" in refused.err.payload.to_bytes().decode()  # a pattern changes none
    finally:
        served.undeclare()


def test_the_replay_controls_are_the_operators_on_a_secured_domain() -> None:
    from zccm.security.access import operator_keys

    shapes = [zenoh.KeyExpr(k) for k in operator_keys()]
    for op in REPLAY_OPS:
        assert any(s.intersects(zenoh.KeyExpr(keys.replay_control("vm-1", op))) for s in shapes)


def test_keys_on_a_terminal_pause_and_step_and_the_terminal_is_left_as_it_was(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import termios

    leader, follower = pty.openpty()
    terminal = os.fdopen(follower, "r")
    monkeypatch.setattr("sys.stdin", terminal)
    before = termios.tcgetattr(follower)
    control = PlayControl()
    with playback.terminal_keys(control) as keyed:
        assert keyed
        os.write(leader, b" ")
        wait_for(lambda: control.paused, timeout=5)
        os.write(leader, b"s")
        wait_for(lambda: control._steps == 1, timeout=5)
        os.write(leader, b" ")
        wait_for(lambda: not control.paused, timeout=5)
    assert termios.tcgetattr(follower) == before
    os.close(leader)
    terminal.close()


def test_progress_lines_say_how_far_of_how_long(monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(playback, "EVERY", 0.05)
    with playback.progress_lines("replay", 20.0, lambda: (5.0, 42, ", paused")):
        time.sleep(0.2)
    line = capsys.readouterr().err.splitlines()[0]
    assert line == "replay: 5.0 of 20.0 s (25 %), 42 messages, paused"
    assert playback.recording_span(OLD) == pytest.approx(4.154, abs=0.01)


def test_replay_control_drives_a_running_replay(procs: Processes, here: InProcess) -> None:
    replay = procs.start("replay", str(OLD), "--topics", ODOMETRY[0], "--start-paused")
    wait_for(lambda: here.run("replay-control", "status").returncode == 0, timeout=60)
    status = json.loads(here.run("replay-control", "status").stdout)
    assert status["paused"] is True and status["published"] == 0
    stepped = here.run("replay-control", "step")
    assert stepped.returncode == 0, stepped.stderr
    assert here.run("replay-control", "resume").returncode == 0
    _, err = replay.communicate(timeout=60)
    assert replay.returncode == 0 and "published 599 messages" in err, err
    assert "`zccm replay-control pause|resume|step --player" in err
    gone = here.run("replay-control", "status", "--timeout", "0.5")
    assert gone.returncode == 1 and "no `zccm replay` is running" in gone.stderr


def test_mcap_cat_prints_each_message_and_refuses_a_selection_of_nothing(
        here: InProcess, tmp_path: Path) -> None:
    result = here.run("mcap", "cat", str(OLD), "--topics", "explorer/command")
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert result.returncode == 0 and len(rows) == 18
    assert rows[0]["topic"] == "zccm/thesis-camera/explorer/command"
    assert set(rows[0]["data"]) >= {"u1", "u2", "stamp"}
    exported = tmp_path / "ros2.mcap"
    assert here.run("mcap", "export", "--ros2", str(OLD), str(exported)).returncode == 0
    tf = here.run("mcap", "cat", str(exported), "--topics", "/tf_static").stdout
    [static] = [json.loads(line) for line in tf.splitlines()]
    assert static["data"]["transforms"][0]["child_frame_id"] == "odom"  # CDR, decoded
    nothing = here.run("mcap", "cat", str(OLD), "--topics", "nobody/*")
    assert nothing.returncode == 1 and "nothing to print" in nothing.stderr


def test_an_export_that_selects_nothing_says_so_and_leaves_nothing(
        here: InProcess, tmp_path: Path) -> None:
    for form, target in (("--ros2", tmp_path / "out.mcap"), ("--rosbag2", tmp_path / "bag")):
        result = here.run("mcap", "export", form, str(OLD), str(target), "--start", "0.2",
                           "--end", "0.7")
        assert result.returncode == 1 and "nothing exported" in result.stderr, result.stderr
        assert not target.exists()


def test_the_recorded_log_is_gathered_for_one_log_panel() -> None:
    """Every instance's log record is also on the deployment's @log, in Foxglove's Log."""
    from zccm.data.recording import channel_form, foxglove_extras
    from zccm.wire.protocol import LogEvent

    event = LogEvent(stamp=1.5, level="WARNING", logger="zccm.mapper", message="late")
    payload, _ = event.encode()
    form = channel_form(f"application/json;{LogEvent.type_name()}", payload, None)
    [(key, schema, shape)] = foxglove_extras("zccm/plan/mapper/@admin/event/log", form,
                                             payload, None)
    assert (key, schema, shape["message"], shape["level"]) == ("zccm/plan/@log",
                                                               "foxglove.Log", "late", 3)
