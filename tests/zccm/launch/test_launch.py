"""Launching plans for real: containers in processes, Zenoh between them, clean endings."""

from __future__ import annotations

import json
import os
import re
import signal
from pathlib import Path

import pytest

from tests.conftest import PLANS, Processes, processes_with_env, read_launch, wait_for


def test_events_and_facet_calls_cross_containers(procs: Processes, tmp_path: Path,
                                                 domain_port: int) -> None:
    result = procs.run("launch", str(PLANS / "two_nodes.yaml"), "--out", str(tmp_path),
                       "--duration", "30")
    assert result.returncode == 0, result.stderr
    report = read_launch(tmp_path)
    listener, caller = report["instances"]["listener"], report["instances"]["caller"]
    assert listener["state"] == "finished" and listener["node"] == "station"
    heard = json.loads((tmp_path / "listener.json").read_text())
    assert heard[:40] == list(range(1, 41)), "sink activated before its source: nothing lost"
    assert report["instances"]["talker"]["counters"]["sent"] >= 40
    assert caller["result"]["add"] == 5.0
    assert caller["result"]["divide"].startswith("RemoteError: ")
    assert "ZeroDivisionError: float division by zero" in caller["result"]["divide"]
    assert caller["result"]["slow"].startswith("CallTimeout: ")
    assert "4 instances active on robot, station" in result.stderr
    assert not processes_with_env("ZCCM_PORT", str(domain_port))


def test_a_latest_only_sink_skips_a_backlog_and_counts_it(procs: Processes,
                                                          tmp_path: Path) -> None:
    result = procs.run("launch", str(PLANS / "latest.yaml"), "--out", str(tmp_path),
                       "--duration", "2")
    assert result.returncode == 0, result.stderr
    instances = read_launch(tmp_path)["instances"]
    sent = instances["talker"]["counters"]["sent"]
    heard = json.loads((tmp_path / "laggard.json").read_text())
    assert heard[-1] == sent and heard == sorted(heard) and len(heard) < sent / 2
    counters = instances["laggard"]["counters"]
    assert counters["received"] + counters["superseded"] == sent
    assert counters["dropped"] == 0


def test_a_receptacle_without_provider(procs: Processes, tmp_path: Path) -> None:
    result = procs.run("launch", str(PLANS / "unbound.yaml"), "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "receptacle unbound.echo is not connected" in result.stderr
    assert read_launch(tmp_path)["instances"]["unbound"]["result"] == {"error": "NotConnected"}
    # Only the station node: the calculator on robot never starts, so nobody answers.
    result = procs.run("launch", str(PLANS / "two_nodes.yaml"), "--node", "station",
                       "--out", str(tmp_path), "--duration", "3")
    caller = read_launch(tmp_path, "launch-station.json")["instances"]["caller"]
    assert caller["result"]["add"].startswith("ProviderUnavailable: ")


def test_a_component_that_raises_is_restarted(procs: Processes, tmp_path: Path) -> None:
    result = procs.run("launch", str(PLANS / "crash.yaml"), "--out", str(tmp_path),
                       "--duration", "30")
    assert result.returncode == 0, result.stderr
    listener = read_launch(tmp_path)["instances"]["listener"]
    assert listener["restarts"] == 1 and listener["state"] == "finished"
    assert "crash on message 5" in result.stderr
    assert "listener: restarted (1), active" in result.stderr
    assert read_launch(tmp_path)["instances"]["talker"]["state"] == "active"


def test_a_run_whose_result_says_it_failed_is_a_failed_launch(procs: Processes,
                                                              tmp_path: Path) -> None:
    failed = procs.run("launch", str(PLANS / "verdict.yaml"), "--out", str(tmp_path))
    assert failed.returncode == 1, failed.stderr[-2000:]
    assert "error: verdict: the result says the run failed (success false)" in failed.stderr
    outcome = json.loads((tmp_path / "launch.json").read_text())
    assert outcome["exit_code"] == 1
    assert outcome["reason"] == "verdict: the result says the run failed"
    assert outcome["instances"]["verdict"]["result"] == {"success": False}
    passed = procs.run("launch", str(PLANS / "verdict.yaml"), "--set", "verdict.success=true",
                       "--out", str(tmp_path / "passed"))
    assert passed.returncode == 0, passed.stderr[-2000:]


def test_a_launch_whose_reader_went_away_still_shuts_down(procs: Processes, tmp_path: Path,
                                                         domain_port: int) -> None:
    """A parent that dies leaves the launcher writing to a broken pipe: it must still stop."""
    launch = procs.start("launch", str(PLANS / "two_nodes.yaml"), "--out", str(tmp_path),
                         "--set", "listener.expect=0")
    wait_for(lambda: procs.active() >= 3)
    assert launch.stdout is not None and launch.stderr is not None
    launch.stdout.close()
    launch.stderr.close()
    launch.send_signal(signal.SIGTERM)
    assert launch.wait(timeout=30) == 130
    wait_for(lambda: not processes_with_env("ZCCM_PORT", str(domain_port)))
    assert (tmp_path / "listener.json").exists(), "passivate() ran on shutdown"


def test_bad_payloads_are_dropped_counted_and_logged(procs: Processes,
                                                     tmp_path: Path, domain_port: int) -> None:
    launch = procs.start("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path))
    # active, not only listed: a payload for a configured instance is dropped for that
    wait_for(lambda: any("listener" in line and "active" in line
                         for line in procs.run("list").stdout.splitlines()))
    # from a process that cannot import the type, so the sink is the one to refuse it
    bad_value = procs.run("pub", "listener.count", '{"n": "three"}',
                          "--type", "demo_components.Count")
    assert bad_value.returncode == 1 and "listener dropped 1 of 1" in bad_value.stderr
    wrong_type = procs.run("pub", "listener.count", '{"value": 1}',
                           "--type", "demo_components.Other")
    assert wrong_type.returncode == 1 and "message type 'demo_components.Other'" in \
        wrong_type.stderr
    def dropped_twice() -> str | None:
        text = procs.run("ports", "listener").stdout
        return text if "dropped=2" in text else None

    ports = wait_for(dropped_twice)
    assert "active" in ports
    launch.send_signal(signal.SIGINT)
    _, err = launch.communicate(timeout=30)
    assert launch.returncode == 130
    assert "invalid demo_components.Count: n: Input should be a valid integer" in err
    assert "zccm/services/listener/count" in err
    assert "message type 'demo_components.Other', port 'count' takes" in err
    report = read_launch(tmp_path)
    assert report["instances"]["listener"]["counters"]["dropped"] == 2
    assert report["instances"]["listener"]["state"] == "active"
    assert not processes_with_env("ZCCM_PORT", str(domain_port))


def test_sigterm_stops_everything(procs: Processes, tmp_path: Path, domain_port: int) -> None:
    launch = procs.start("launch", str(PLANS / "two_nodes.yaml"), "--out", str(tmp_path),
                         "--set", "listener.expect=0")
    wait_for(lambda: procs.active() >= 3)
    assert len(processes_with_env("ZCCM_PORT", str(domain_port))) >= 3  # launcher + 2 containers
    launch.send_signal(signal.SIGTERM)
    launch.communicate(timeout=30)
    assert launch.returncode == 130
    wait_for(lambda: not processes_with_env("ZCCM_PORT", str(domain_port)))
    heard = json.loads((tmp_path / "listener.json").read_text())
    assert heard, "passivate() ran on shutdown and wrote its file"


@pytest.mark.parametrize("lead", ["0.05", "0"])
def test_simulated_clock_drives_sleeps_and_timers(procs: Processes, tmp_path: Path,
                                                  lead: str) -> None:
    result = procs.run("launch", str(PLANS / "simclock.yaml"), "--out", str(tmp_path),
                       "--duration", "60", "--set", f"clock.lead={lead}")
    assert result.returncode == 0, result.stderr
    prog = read_launch(tmp_path)["instances"]["prog"]
    assert prog["result"]["steps"] == 20
    sim_now = prog["result"]["sim_now"]  # after 20 sleeps of 0.05 s from the first tick
    # the clock runs on until the launcher, told prog finished, stops it: a loaded machine's
    # reaction, so what counts is what was heard by then
    heard_at = json.loads((tmp_path / "listener.at.json").read_text())
    by_then = sum(t <= sim_now + 1e-9 for t in heard_at)
    if lead == "0":  # exact: the same instants on any machine
        assert sim_now == pytest.approx(1.01)
        assert by_then == 10, heard_at
    else:  # windowed: a sleep ends at most one lead late, however busy the machine
        assert 0.99 <= sim_now <= 20 * (0.05 + 0.05)
        assert 8 <= by_then <= 10 * sim_now + 3, heard_at  # a 10 Hz timer over that time
    assert "progress prog: 20/20 (100%) working" in result.stderr  # plain lines, no terminal


def test_a_bad_override_is_refused_before_launch(procs: Processes, tmp_path: Path,
                                                 domain_port: int) -> None:
    result = procs.run("launch", str(PLANS / "services.yaml"), "--set", "talker.rate=fast",
                       "--out", str(tmp_path))
    assert result.returncode == 2
    assert "error: --set talker.rate: Input should be a valid number" in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "launch.json").exists()


def test_two_node_managers_run_one_plan(procs: Processes, tmp_path: Path,
                                        domain_port: int) -> None:
    from tests.conftest import free_port

    robot, station = free_port(), free_port()
    domain = tmp_path / "domain.yaml"
    domain.write_text((PLANS / "domain_two_hosts.yaml.in").read_text()
                      .replace("@ROBOT@", str(robot)).replace("@STATION@", str(station)))
    managers = [procs.start("node", name, "--domain", str(domain)) for name in ("robot", "station")]
    wait_for(lambda: "node managers: robot, station" in
             procs.run("list", "--domain", str(domain)).stdout)
    result = procs.run("launch", str(PLANS / "two_nodes.yaml"), "--domain", str(domain),
                       "--out", str(tmp_path), "--duration", "30")
    assert result.returncode == 0, result.stderr
    assert "robot: started by its node manager" in result.stderr
    assert "station: started by its node manager" in result.stderr
    report = read_launch(tmp_path)
    assert report["instances"]["listener"]["state"] == "finished"
    assert report["instances"]["caller"]["result"]["add"] == 5.0
    # The managers outlive the run, its containers do not.
    assert all(m.poll() is None for m in managers)
    wait_for(lambda: len(processes_with_env("ZCCM_PORT", str(domain_port))) == 2)
    for manager in managers:
        manager.send_signal(signal.SIGTERM)
        manager.communicate(timeout=15)
        assert manager.returncode == 0
    wait_for(lambda: not processes_with_env("ZCCM_PORT", str(domain_port)))


def two_managers(procs: Processes, tmp_path: Path, extra: str = "") -> Path:
    """Node managers of robot and station on loopback ports of their own; their domain."""
    from tests.conftest import free_port

    domain = tmp_path / "domain.yaml"
    domain.write_text(extra + (PLANS / "domain_two_hosts.yaml.in").read_text()
                      .replace("@ROBOT@", str(free_port()))
                      .replace("@STATION@", str(free_port())))
    for name in ("robot", "station"):
        procs.start("node", name, "--domain", str(domain))
    wait_for(lambda: "node managers: robot, station" in
             procs.run("list", "--domain", str(domain)).stdout)
    return domain


def test_a_run_whose_launcher_died_is_adopted_and_ended_with_its_report(
        procs: Processes, tmp_path: Path, domain_port: int) -> None:
    domain = two_managers(procs, tmp_path)
    plan = str(PLANS / "adopt.yaml")
    first = procs.start("launch", plan, "--domain", str(domain), "--out", str(tmp_path / "a"))
    wait_for(lambda: procs.active(domain) == 2, timeout=60)
    alive = procs.run("launch", plan, "--adopt", "--domain", str(domain),
                      "--out", str(tmp_path / "refused"))
    assert alive.returncode == 1 and "Traceback" not in alive.stderr, alive.stderr
    assert ("error: deployment adopt has its launcher (node robot is launched from "
            f"{plan} on ") in alive.stderr
    assert "--adopt takes over only a run whose launcher is gone" in alive.stderr
    os.killpg(first.pid, signal.SIGKILL)  # its containers are the node managers'
    first.communicate()
    result = procs.run("launch", plan, "--adopt", "--domain", str(domain),
                       "--out", str(tmp_path / "b"), "--duration", "2")
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    assert "robot: container " in result.stderr and "adopted from its node manager" in result.stderr
    assert "adopt: adopted 2 instances on robot, station (listener active, talker active)" \
        in result.stderr
    report = read_launch(tmp_path / "b")
    assert report["exit_code"] == 0
    assert {i["state"] for i in report["instances"].values()} == {"active"}
    assert report["instances"]["listener"]["counters"]["received"] > 0
    # the adopter ended the run: only the two managers are left
    wait_for(lambda: len(processes_with_env("ZCCM_PORT", str(domain_port))) == 2)


def test_a_run_its_node_managers_ended_says_why_to_adopt_and_list(procs: Processes,
                                                                  tmp_path: Path) -> None:
    domain = two_managers(procs, tmp_path, extra="operator_grace: 1\n")
    plan = str(PLANS / "adopt.yaml")
    first = procs.start("launch", plan, "--domain", str(domain), "--out", str(tmp_path / "a"))
    wait_for(lambda: procs.active(domain) == 2, timeout=60)
    os.killpg(first.pid, signal.SIGKILL)
    first.communicate()
    listed = wait_for(lambda: (out := procs.run("list", "--domain", str(domain)).stdout)
                      .count("ended by node") == 2 and out, timeout=30,
                      describe=lambda: procs.run("list", "--domain", str(domain)))
    assert "no live instances" in listed
    assert re.search(r"ended by node robot at \d{4}-\d\d-\d\d \d\d:\d\d:\d\d: adopt "
                     r"\(container \d+\): its launcher had been gone for \d+\.\d s, past "
                     r"the domain's operator grace \(1 s\)", listed), listed
    result = procs.run("launch", plan, "--adopt", "--domain", str(domain),
                       "--out", str(tmp_path / "b"))
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    assert re.search(r"error: nothing to adopt of adopt on node robot: its node manager ended "
                     r"it at \d\d:\d\d:\d\d: its launcher had been gone for", result.stderr)
    assert read_launch(tmp_path / "b")["exit_code"] == 1


def test_of_two_launches_together_or_beside_a_live_one_exactly_one_runs(
        procs: Processes, tmp_path: Path, cpu_load: None) -> None:
    """Decided by the kernel's lock, not by timing: on a loaded machine the loser exits 1
    naming the live launch and how to run a second copy, and the winner is untouched
    (tools/claim_races.py plays both cases 20 times each)."""
    plan = str(PLANS / "services.yaml")
    pair = [procs.start("launch", plan, "--out", str(tmp_path / side)) for side in "ab"]
    loser = wait_for(lambda: next((x for x in pair if x.poll() is not None), None), timeout=60)
    [winner] = [x for x in pair if x is not loser]
    _, err = loser.communicate()
    assert loser.returncode == 1 and "Traceback" not in err, err
    assert "deployment services is already live: node main is launched from" in err
    assert "ZCCM_PORT=PORT" in err and "rename the plan" in err
    wait_for(lambda: procs.active() == 3, timeout=60)
    beside = procs.run("launch", plan, "--out", str(tmp_path / "c"))
    assert beside.returncode == 1 and "is already live" in beside.stderr
    assert procs.active() == 3  # the winner is untouched
    assert winner.poll() is None
    os.killpg(winner.pid, signal.SIGINT)
    _, err = winner.communicate(timeout=60)
    assert winner.returncode == 130 and "Error" not in err, err


def test_a_launch_stopped_while_coming_up_exits_130(procs: Processes, tmp_path: Path) -> None:
    """Ctrl-C or SIGTERM is 130 however far the launch got; in bring-up it used to be 1."""
    launch = procs.start("launch", str(PLANS / "stuck.yaml"), "--out", str(tmp_path))
    wait_for(lambda: processes_with_env("ZCCM_PORT", procs.env["ZCCM_PORT"])[1:])
    launch.send_signal(signal.SIGTERM)
    _, said = launch.communicate(timeout=60)
    assert launch.returncode == 130, said
    assert "stopped while instances came up" in said
    assert read_launch(tmp_path)["interrupted"] is True


def test_a_container_stuck_coming_up_is_named_with_its_phase(procs: Processes,
                                                             tmp_path: Path) -> None:
    """No progress (no phase, no CPU time) for the domain's stuck time, 10 s: given up on,
    saying where it stuck, and ended."""
    result = procs.run("launch", str(PLANS / "stuck.yaml"), "--out", str(tmp_path), timeout=90)
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    assert ("instances never came up: the container of main made no progress while importing"
            " the plan's components (stopped or hung?)") in result.stderr
    assert not processes_with_env("ZCCM_PORT", procs.env["ZCCM_PORT"])
