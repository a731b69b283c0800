"""The introspection tools against a running plan, as a user at a second terminal uses them."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import pytest

from tests.conftest import PLANS, ZCCM, InProcess, Processes, wait_for


def test_tools_on_a_running_plan(procs: Processes, tmp_path: Path) -> None:
    launch = procs.start("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path))
    listing = wait_for(lambda: (t := procs.run("list").stdout).count("active") == 3 and t)
    assert "services    main  talker" in listing and "demo_components:Talker" in listing

    ports = procs.run("ports", "listener").stdout
    assert "count  sink" in ports and "talker.count" in ports
    assert "frame  sink" in ports
    assert "services/listener on main: active" in ports

    echoed = procs.run("echo", "talker.count", "--count", "3", timeout=20)
    lines = [json.loads(line) for line in echoed.stdout.splitlines()]
    assert len(lines) == 3 and all(m["type"] == "demo_components.Count" for m in lines)
    assert lines[1]["seq"] == lines[0]["seq"] + 1 and lines[0]["data"]["text"] == "hello"
    full_key = procs.run("echo", "zccm/services/talker/count", "--count", "1")
    assert full_key.returncode == 0 and '"key": "zccm/services/talker/count"' in full_key.stdout
    field = procs.run("topic", "echo", "talker.count", "--count", "2", "--field", "text")
    assert field.stdout.splitlines() == ['"hello"', '"hello"'], field.stderr
    misspelt = procs.run("echo", "talker.count", "--count", "1", "--field", "txt")
    assert misspelt.returncode == 1 and "has no field 'txt' (fields: " in misspelt.stderr
    assert "zccm/services/talker/count" in procs.run("topic", "list", "--names").stdout.split()
    completing = ('source <(zccm completion bash); COMP_WORDS=(zccm echo talk); COMP_CWORD=2;'
                  ' _shtab_zccm; printf "%s\\n" "${COMPREPLY[@]}"')
    bin_dir = str(Path(ZCCM[0]).parent)
    completed = subprocess.run(["bash", "-c", completing], capture_output=True, text=True,
                               env=dict(procs.env, PATH=f"{bin_dir}:{procs.env['PATH']}"),
                               timeout=60, check=False)
    assert "talker.count" in completed.stdout.split(), completed.stderr  # a live key

    rate = procs.run("hz", "talker.count", "-w", "20", "--every", "0.5", "--duration",
                     "2.2", timeout=20).stdout
    assert "Hz" in rate and "zccm/services/talker/count" in rate
    assert "window 20 msgs" in rate.strip().splitlines()[-1]  # the last 20, as ros2 -w 20

    topics = json.loads(procs.run("topic", "list", "--json").stdout)
    count = next(t for t in topics if t["key"] == "zccm/services/talker/count")
    assert count["type"] == "demo_components.Count"
    assert count["publishers"] == ["services/talker.count"]
    assert "services/listener.count" in count["subscribers"]
    described = procs.run("topic", "info", "talker.count").stdout
    assert "type: demo_components.Count" in described and "publishers (1)" in described
    unknown_key = procs.run("topic", "info", "zccm/services/nobody/here")
    assert unknown_key.returncode == 1 and "no live instance publishes" in unknown_key.stderr
    checked = procs.run("doctor")
    assert checked.returncode == 0, checked.stdout
    assert "live: 3 instances in services" in checked.stdout and "FAIL" not in checked.stdout
    measured = float(rate.strip().splitlines()[-1].split(": ")[1].split(" Hz")[0])
    assert 25 < measured < 75  # 50 Hz on a busy machine

    added = procs.run("call", "calculator.arithmetic.add", '{"a": 1, "b": 2}')
    assert added.stdout.strip() == "3.0"
    remote = procs.run("call", "calculator.arithmetic.divide", '{"a": 1, "b": 0}')
    assert remote.returncode == 1 and "ZeroDivisionError" in remote.stderr
    wrong_args = procs.run("call", "calculator.arithmetic.add", '{"a": "x"}')
    assert wrong_args.returncode == 1 and "InvalidArguments" in wrong_args.stderr

    assert procs.run("config", "get", "talker", "rate").stdout.strip() == "50.0"
    assert procs.run("config", "set", "talker", "rate", "5").stdout.strip() == '{"rate": 5.0}'
    refused = procs.run("config", "set", "talker", "rate", "fast")
    assert refused.returncode == 1 and "InvalidAttributes" in refused.stderr
    assert "valid number" in refused.stderr and "Traceback" not in refused.stderr
    unknown = procs.run("config", "set", "talker", "speed", "1")
    assert unknown.returncode == 1 and "unknown attributes: speed" in unknown.stderr
    slower = procs.run("topic", "hz", "talker.count", "--duration", "2.2", timeout=20).stdout
    assert float(slower.strip().splitlines()[-1].split(": ")[1].split(" Hz")[0]) < 10

    illegal = procs.run("call", "talker.@admin.remove", "{}")
    assert illegal.returncode == 1 and "cannot remove from state 'active'" in illegal.stderr
    state = json.loads(procs.run("call", "talker.@admin.state").stdout)  # a StateReply
    assert state == {"state": "active", "restarts": 0, "text": "", "result": None}

    published = procs.run("pub", "listener.count", '{"n": 1000}')
    assert published.returncode == 0 and "demo_components.Count" in published.stdout
    missing = procs.run("ports", "nobody")
    assert missing.returncode == 1 and "no live instance 'nobody'" in missing.stderr

    launch.send_signal(signal.SIGINT)
    launch.communicate(timeout=120)
    heard = json.loads((tmp_path / "listener.json").read_text())
    assert 1000 in heard


def test_version_interfaces_and_completion(here: InProcess) -> None:
    version = here.run("--version")
    assert version.returncode == 0 and version.stdout.startswith("zccm ")
    assert "eclipse-zenoh 1." in version.stdout
    assert "thesis.Pose2D" in here.run("interface", "list").stdout.split()
    shown = here.run("interface", "show", "thesis.Pose2D")
    assert set(json.loads(shown.stdout)["properties"]) >= {"x", "y", "theta", "stamp"}
    assert "Foxglove shows it as foxglove.PoseInFrame" in shown.stderr
    foxglove = here.run("interface", "show", "foxglove.PoseInFrame")  # as Foxglove names it
    assert set(json.loads(foxglove.stdout)["properties"]) >= {"pose", "frame_id"}
    assert "zccm writes thesis.OdometryEstimate, thesis.Pose2D in it" in foxglove.stderr
    unknown = here.run("interface", "show", "thesis.Nothing")
    assert unknown.returncode == 1 and "no such message type" in unknown.stderr
    script = here.run("completion", "bash").stdout
    assert "replay" in script and "--topics" in script


def test_list_options_leave_the_positionals_alone() -> None:
    from zccm.cli.main import parser

    args = parser().parse_args(["replay", "--topics", "camera/*", "run.mcap", "--replace",
                                "camera,detector", "--replace", "mapper"])
    assert (args.file, args.topics, args.replace) == ("run.mcap", ["camera/*"],
                                                      ["camera", "detector", "mapper"])


def test_list_with_nothing_running(here: InProcess) -> None:
    result = here.run("list")
    assert result.returncode == 0 and "no live instances" in result.stdout


def test_graph_draws_events_and_facets_differently(here: InProcess, tmp_path: Path) -> None:
    dot = here.run("graph", str(PLANS / "two_nodes.yaml")).stdout
    assert '"talker" -> "listener" [label="count -> count"]' in dot
    assert '"caller" -> "calculator" [style=dashed' in dot
    assert 'subgraph "cluster_robot"' in dot and 'subgraph "cluster_station"' in dot
    written = here.run("graph", str(PLANS / "two_nodes.yaml"), "-o", str(tmp_path / "g.dot"))
    assert written.returncode == 0 and (tmp_path / "g.dot").read_text() == dot
    bad = here.run("graph", str(PLANS / "two_nodes.yaml"), "-o", str(tmp_path / "g.jpg"))
    assert bad.returncode == 2 and "unknown format 'jpg'" in bad.stderr


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_long_running_tool_ends_on_a_signal_also_as_a_scripts_background_job(
        procs: Processes, sig: signal.Signals, code: int) -> None:
    """A background job of a script inherits SIGINT ignored; the tool installs its own."""
    echo = subprocess.Popen(
        [*ZCCM, "echo", "zccm/nobody/x/y"], env=procs.env, text=True, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    procs.started.append(echo)
    wait_for(lambda: _catches(echo.pid, sig), timeout=60)  # its handler installed, so ready
    echo.send_signal(sig)
    _, err = echo.communicate(timeout=120)
    assert echo.returncode == code and f"zccm echo: stopped by {sig.name}" in err, err
    assert "Traceback" not in err


def _catches(pid: int, sig: signal.Signals) -> bool:
    """Whether process ``pid`` has a handler for ``sig`` (its SigCgt mask in /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    return False
