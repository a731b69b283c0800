"""Hostile and mistaken inputs: every one gets one clear line and exit 1 or 2, no traceback,
no hang, nothing destroyed. Table-driven where the case is one command; the faults of live
launches are their own tests below."""

from __future__ import annotations

import io
import json
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.writer import CompressionType, Writer

from tests.conftest import PLANS, ROOT, Processes, read_launch, wait_for
from zccm.cli.main import main
from zccm.data.mcapfile import MAGIC, summarise

GOOD_PLAN = """name: hostile
instances:
  talker: {type: "demo_components:Talker", attributes: {rate: 50}}
  listener: {type: "demo_components:Listener"}
connections:
  - {from: talker.count, to: listener.count}
"""
LAUGHS = "".join(
    f"{chr(97 + k)}: &{chr(97 + k)} [{', '.join([f'*{chr(96 + k)}'] * 9) if k else '1'}]\n"
    for k in range(9))


# (id, files to write, arguments with {file} and {tmp} for paths, exit code, error text)
CASES: list[tuple[str, dict[str, str | bytes], list[str], int, str]] = [
    ("billion laughs", {"p": LAUGHS}, ["validate", "{p}"], 2,
     "the document expands to more than 100000 values (aliases of aliases?)"),
    ("random bytes", {"p": bytes(range(128, 256))}, ["validate", "{p}"], 2,
     "p:1: not UTF-8 text"),
    ("a NUL byte", {"p": "name: x\x00\n"}, ["validate", "{p}"], 2,
     "p:1: invalid YAML: character"),
    ("a list as a key", {"p": "name: x\n? [1, 2]\n: 3\n"}, ["validate", "{p}"], 2,
     "p:2:3: key: a mapping key must be a plain value"),
    ("nesting 5000 deep", {"p": "a: " + "[" * 5000 + "]" * 5000}, ["validate", "{p}"], 2,
     "nested deeper than 64 levels"),
    ("a folder as plan", {}, ["validate", "{tmp}"], 2, "is a folder"),
    ("an attribute below a value", {"p": GOOD_PLAN},
     ["validate", "{p}", "--set", "talker.rate.x=1"], 2,
     "--set talker.rate.x=1: talker.rate is a value, not a mapping"),
    ("a rate of 0", {"p": GOOD_PLAN.replace("rate: 50", "rate: 0")}, ["validate", "{p}"], 2,
     "p:3:57: instances.talker.attributes.rate: the rate of a timer, in Hz, must be from"),
    ("a negative rate", {"p": GOOD_PLAN}, ["validate", "{p}", "--set", "talker.rate=-5"], 2,
     "--set talker.rate: the rate of a timer, in Hz, must be from 1e-06 to 1e+06 (got -5.0)"),
    ("a rate of nan", {"p": GOOD_PLAN}, ["validate", "{p}", "--set", "talker.rate=.nan"], 2,
     "--set talker.rate: Input should be a finite number"),
    ("an endpoint without a port", {"p": GOOD_PLAN, "d": "nodes:\n  main: {listen: "
                                                          "[tcp/not-an-address]}\n"},
     ["validate", "{p}", "--domain", "{d}"], 2,
     "d:2:19: nodes.main.listen[0]: 'tcp/not-an-address': 'not-an-address' needs a port"),
    ("an endpoint that is garbage", {"p": GOOD_PLAN, "d": "nodes:\n  main: {connect: "
                                                          "[garbage]}\n"},
     ["validate", "{p}", "--domain", "{d}"], 2, "'garbage': expected PROTOCOL/HOST:PORT"),
    ("a domain of random bytes", {"p": GOOD_PLAN, "d": bytes(range(200, 256))},
     ["validate", "{p}", "--domain", "{d}"], 2, "d:1: not UTF-8 text"),
    ("--out an existing file", {"p": GOOD_PLAN, "f": "x"}, ["launch", "{p}", "--out", "{f}"],
     2, "exists and is not a folder"),
    ("--record into a missing folder", {"p": GOOD_PLAN},
     ["launch", "{p}", "--record", "{tmp}/nowhere/x.mcap"], 2,
     "the folder {tmp}/nowhere does not exist"),
    ("graph into a folder", {"p": GOOD_PLAN}, ["graph", "{p}", "-o", "{tmp}"], 2,
     "is a folder; give a file name"),
    ("recover onto its input", {"r": b""}, ["mcap", "recover", "{r}", "{r}"], 2,
     "OUT r: is the input r itself"),
    ("recover an empty file", {"r": b""}, ["mcap", "recover", "{r}", "{tmp}/o.mcap"], 1,
     "an empty file"),
    ("recover random bytes", {"r": bytes(range(256))}, ["mcap", "recover", "{r}",
                                                         "{tmp}/o.mcap"], 1,
     "not an MCAP recording"),
    ("recover a folder", {}, ["mcap", "recover", "{tmp}", "{tmp}/o.mcap"], 1, "is a folder"),
    ("recover into a missing folder", {"r": b""},
     ["mcap", "recover", "{r}", "{tmp}/nowhere/o.mcap"], 2, "does not exist"),
    ("info of random bytes", {"r": bytes(range(256))}, ["info", "{r}"], 1,
     "not an MCAP recording"),
    ("replay ending before it starts", {},
     ["replay", str(ROOT / "tests/data/recorded_v0_1.mcap"), "--start", "3", "--end", "1"], 1,
     "--end 1 must come after --start 3"),
    ("replay whose filter selects nothing", {},
     ["replay", str(ROOT / "tests/data/recorded_v0_1.mcap"), "--topics", "nothing/*",
      "--rate", "0"], 1,
     "no message matches --topics, --exclude, --start and --end"),
    ("replay starting past its end", {},
     ["replay", str(ROOT / "tests/data/recorded_v0_1.mcap"), "--start", "100", "--rate", "0"],
     1, "--start 100 is past the end of"),
    ("a plan with no instance", {"p": "name: empty\ninstances: {}\n"}, ["validate", "{p}"], 2,
     "p:2:1: instances: Dictionary should have at least 1 item"),
    ("a component module that exits", {"p": GOOD_PLAN.replace("demo_components:Listener",
                                                              "exiter:Exiter"),
                                       "exiter.py": "import sys\nsys.exit(3)\n"},
     ["validate", "{p}"], 2, "module 'exiter' failed to import: SystemExit: 3"),
    ("an infinite clock", {"p": GOOD_PLAN.replace("instances:", "clock: {source: talker, "
                                                  "rate: .inf}\ninstances:")},
     ["validate", "{p}"], 2, "p:2:25: clock.rate: Input should be a finite number"),
    ("a clock step that floods", {"p": GOOD_PLAN.replace("instances:", "clock: {source: "
                                                          "talker}\ninstances:")},
     ["validate", "{p}", "--set", "clock.step=1e-9"], 2,
     "--set clock.step: step 1e-09 s at rate 1 is 1000000000 ticks per wall second"),
    ("a pose one item short", {"p": "name: t\ninstances:\n  robot: {type: PioneerSim}\n"},
     ["validate", "{p}", "--set", "robot.start=[1, 2]"], 2,
     "--set robot.start: too few items: item 2 is missing"),
    ("a camera at 0 fps", {"p": GOOD_PLAN.replace('"demo_components:Listener"}',
                                                  '"SimCamera", attributes: {fps: 0}}')},
     ["validate", "{p}"], 2, "instances.listener.attributes.fps: Input should be greater than 0"),
    ("pub of a wrong-shaped message", {},
     ["pub", "zccm/nobody/sensor/observation", '{"stamp": "soon"}', "--type",
      "thesis.SensorObservation"], 1, "not a valid thesis.SensorObservation: stamp: "),
    ("pub of a 300-character type", {}, ["pub", "zccm/a/b/c", "{}", "--type", "x" * 300], 1,
     "a type name is letters, digits"),
    # files: no output is ever one of the inputs, a device, or written through a link
    ("export onto its input", {"r": b""}, ["mcap", "export", "--ros2", "r", "./r"], 2,
     "OUT ./r: is the input r itself"),
    ("launch recording onto its plan", {"p": GOOD_PLAN}, ["launch", "{p}", "--record", "p"], 2,
     "--record p: is the input p itself"),
    ("replay recording onto its input", {"r": b""},
     ["replay", "r", "--replace", "talker", "--record", "./r"], 2,
     "--record ./r: is the input r itself"),
    ("recover onto a device", {"r": b""}, ["mcap", "recover", "{r}", "/dev/null"], 2,
     "OUT /dev/null: exists and is a character device"),
    ("/dev/zero as a plan", {}, ["validate", "/dev/zero"], 2,
     "/dev/zero: is a character device, not a regular file"),
    ("/dev/zero as a domain", {"p": GOOD_PLAN}, ["validate", "{p}", "--domain", "/dev/zero"], 2,
     "/dev/zero: is a character device, not a regular file"),
    ("/dev/zero as a recording", {}, ["info", "/dev/zero"], 1,
     "/dev/zero: is a character device, not a regular file"),
    # plan values: each scalar a value or an error at its place
    ("a float that is not", {"p": GOOD_PLAN.replace("rate: 50", "rate: !!float abc")},
     ["validate", "{p}"], 2, "p:3:63: instances.talker.attributes.rate: 'abc' is not a valid"
     " float"),
    ("a bool that is not", {"p": GOOD_PLAN.replace("rate: 50", "rate: !!bool maybe")},
     ["validate", "{p}"], 2, "'maybe' is not a valid bool"),
    ("a 5000-digit integer", {"p": GOOD_PLAN.replace("rate: 50", "rate: " + "9" * 5000)},
     ["validate", "{p}"], 2, "(5000 characters)' is not a valid int"),
    ("an integer beyond 64 bits", {"p": GOOD_PLAN.replace("rate: 50", "rate: " + "9" * 30)},
     ["validate", "{p}"], 2, "does not fit in 64 bits"),
    ("a date that does not exist", {"p": GOOD_PLAN + "extra: 2026-02-30\n"},
     ["validate", "{p}"], 2, "p:7:8: extra: '2026-02-30' is not a valid timestamp"),
    ("a tag on a mapping", {"p": GOOD_PLAN.replace("{rate: 50}", "!!set {rate: 50}")},
     ["validate", "{p}"], 2, "the tag set is not supported on a mapping or a list"),
    ("a tag on a list", {"p": GOOD_PLAN.replace("connections:", "connections: !!omap")},
     ["validate", "{p}"], 2, "p:5:14: connections: the tag omap is not supported"),
    # numbers and names
    ("a timer at 1e-300 Hz", {"p": GOOD_PLAN}, ["validate", "{p}", "--set", "talker.rate=1e-300"],
     2, "the rate of a timer, in Hz, must be from 1e-06 to 1e+06 (got 1e-300)"),
    ("a 500 KB deployment name",
     {"p": GOOD_PLAN.replace("name: hostile", "name: " + "a" * 500_000)}, ["validate", "{p}"], 2,
     "(500000 characters)' is not a valid name (letters, digits"),
    ("pub of JSON 30 000 deep", {}, ["pub", "zccm/a/b/c", "[" * 30_000 + "]" * 30_000], 1,
     "payload: nested 30000 deep; JSON given here nests at most 64 deep"),
    ("call with JSON 30 000 deep", {}, ["call", "a.b.c", "[" * 30_000 + "]" * 30_000], 1,
     "arguments: nested 30000 deep"),
    ("a type name that would import code", {}, ["interface", "show", "numpy.f2py.__main__.X"],
     1, "numpy.f2py.__main__.X: no such message type here"),
]
USAGE = [  # argparse's own refusals: exit 2, a usage line, no traceback
    ["launch", "deployments/hello.yaml", "--duration", "-1"],
    ["replay", "x.mcap", "--rate", "nan"],
    ["pub", "a/b/c", "{}", "--count", "2", "--rate", "0"],
    ["hz", "a/b/c", "--window", "-1"],
    ["hz", "a/b/c", "--window", "0"],
    ["echo", "a/b/c", "--count", "0"],
    ["hz", "a/b/c", "--every", "1e300"],
    ["record", "--duration", "1e300"],
    ["certs", "deployments/hello.yaml", "--out", "x", "--days", "99999999"],
    ["view", "--port", "-1"],
    ["launch", "deployments/hello.yaml", "--view", "--view-port", "99999"],
    ["pub", "a/b/c", "{}", "--count", "2", "--rate", "1e-300"],
]


@pytest.mark.parametrize(("files", "argv", "code", "expected"),
                         [case[1:] for case in CASES], ids=[case[0] for case in CASES])
def test_a_bad_input_is_one_clear_line(files: dict[str, str | bytes], argv: list[str],
                                       code: int, expected: str, tmp_path: Path,
                                       domain_port: int, capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    monkeypatch.chdir(tmp_path)  # error messages name the files as given: p, d, r
    for name, content in files.items():
        (tmp_path / name).write_bytes(content if isinstance(content, bytes)
                                      else content.encode())
    given = {name: (tmp_path / name).read_bytes() for name in files}
    args = [arg.replace("{tmp}", str(tmp_path)) for arg in argv]
    assert main([a if a not in ("{p}", "{d}", "{r}", "{f}") else a[1] for a in args]) == code
    err = capsys.readouterr().err
    assert expected.format(tmp=tmp_path) in err, err
    assert err.startswith("error: ") and "Traceback" not in err
    for name, content in given.items():  # nothing given is changed
        assert (tmp_path / name).read_bytes() == content
    assert not (tmp_path / "nowhere").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]
    assert "numpy.f2py.__main__" not in sys.modules  # a name is looked up, never imported


def test_zenoh_messages_lose_the_paths_of_its_build() -> None:
    from zccm.errors import zenoh_reason

    raw = ("failed to lookup address information: Name or service not known at "
           "/root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/io/zenoh-link-commons/src/"
           "lib.rs:62.")
    assert zenoh_reason(raw) == "failed to lookup address information: Name or service not known"


@pytest.mark.parametrize("argv", USAGE, ids=[" ".join(a[:1] + a[2:]) for a in USAGE])
def test_a_bad_option_is_a_usage_error(argv: list[str],
                                       capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "must be a finite number" in err and "Traceback" not in err


# -- recordings cut short ----------------------------------------------------------------
def synthetic_recording(path: Path, messages: int, compression: CompressionType) -> None:
    """One channel, every message in one chunk: a cut in it is a cut mid-chunk."""
    with path.open("wb") as stream:
        writer = Writer(stream, compression=compression, chunk_size=1 << 30)
        writer.start()
        schema = writer.register_schema("n", "jsonschema", b'{"type": "object"}')
        channel = writer.register_channel("zccm/x/a/n", "json", schema)
        for n in range(messages):
            writer.add_message(channel, n * 1000, json.dumps({"n": n, "pad": "x" * 200}).encode(),
                               n * 1000)
        writer.finish()


@pytest.mark.parametrize("compression", [CompressionType.NONE, CompressionType.LZ4])
def test_a_chunk_cut_in_the_middle_gives_back_its_complete_messages(
        tmp_path: Path, compression: CompressionType, capsys: pytest.CaptureFixture[str]) -> None:
    whole = tmp_path / "whole.mcap"
    synthetic_recording(whole, 2000, compression)
    data = whole.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert main(["info", str(cut)]) == 0
    found = summarise(cut)
    assert not found.complete and "cut or damaged" in found.problem
    if compression is CompressionType.NONE:  # lz4 blocks decode whole, or not at all
        assert 500 < found.messages < 2000
    assert main(["mcap", "recover", str(cut), str(tmp_path / "fixed.mcap")]) == 0
    fixed = summarise(tmp_path / "fixed.mcap")
    assert fixed.complete and fixed.messages == found.messages
    assert "Traceback" not in capsys.readouterr().err


def test_every_cut_of_a_real_recording_reads_and_recovers(tmp_path: Path) -> None:
    from zccm.data.mcapfile import RecordingError, recover

    data = (ROOT / "tests/data/recorded_v0_1.mcap").read_bytes()
    previous = 0
    for end in range(9, len(data), len(data) // 40):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[:end])
        try:
            written, _ = recover(cut, tmp_path / "fixed.mcap")
        except RecordingError:
            continue
        assert written == summarise(cut).messages >= previous
        previous = written


# -- faults of live launches -------------------------------------------------------------
def children_of(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    found.append(int(entry.name))
            except (OSError, IndexError, ValueError):
                continue
    return sorted(found)


@pytest.mark.parametrize("fault", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "stopped"])
def test_a_finite_launch_ends_when_a_lost_container_held_what_it_needs(
        procs: Processes, tmp_path: Path, fault: signal.Signals) -> None:
    """Killed, the container ends; stopped, it lives on without a word (its liveliness lapses
    with the lease while the process is there): either way it is lost, and said so."""
    domain = tmp_path / "domain.yaml"
    domain.write_text("lease: 2\n")
    launch = procs.start("launch", str(PLANS / "fault.yaml"), "--out", str(tmp_path),
                         "--domain", str(domain))
    try:
        wait_for(lambda: procs.active(domain) == 2, timeout=60)
    except AssertionError:
        launch.kill()
        raise AssertionError(f"the plan never came up:\n{launch.communicate()[1]}") from None
    source_node, _ = children_of(launch.pid)  # containers start in node order: a, b
    os.kill(source_node, fault)
    _, err = launch.communicate(timeout=120)
    assert launch.returncode == 1
    assert "cannot finish: listener depends on talker" in err
    if fault == signal.SIGSTOP:
        assert "a: container stalled" in err and "ended it" in err
        assert not Path(f"/proc/{source_node}").exists()  # ended, not left stopped
    report = read_launch(tmp_path)
    assert "listener depends on talker" in report["reason"] and report["exit_code"] == 1


def test_a_second_launch_of_a_live_deployment_is_refused(procs: Processes,
                                                         tmp_path: Path) -> None:
    first = procs.start("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path / "1"))
    wait_for(lambda: procs.active() == 3)
    second = procs.run("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path / "2"))
    assert second.returncode == 1 and "Traceback" not in second.stderr
    assert "deployment services is already live" in second.stderr
    assert procs.active() == 3  # the first is untouched
    os.killpg(first.pid, signal.SIGINT)  # a terminal's Ctrl-C: to the whole process group
    _, err = first.communicate(timeout=120)
    assert first.returncode == 130 and "Error" not in err, err
    report = read_launch(tmp_path / "1")  # ended in order: every counter read
    assert report["interrupted"] and all(i["state"] == "active"  # as before the shutdown
                                         for i in report["instances"].values()), report
    assert sum(i["counters"].get("sent", 0) for i in report["instances"].values()) > 0


def test_the_clock_ignores_strangers_and_garbage(procs: Processes, tmp_path: Path,
                                                 domain_port: int,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    from zccm.deploy.domain import Domain, open_session
    from zccm.errors import AdminError
    from zccm.wire.protocol import Ack, ClockCommand, ClockReached, ask

    launch = procs.start("launch", str(PLANS / "lockstep.yaml"), "--out", str(tmp_path),
                         "--duration", "4", "--set", "straggler.work=0")
    session = open_session(Domain())
    try:
        ticks: list[object] = []
        listener = session.declare_subscriber("zccm/lockstep/@clock", ticks.append)
        wait_for(lambda: ticks)  # the launcher's clock runs
        listener.undeclare()
        evil = session.declare_publisher("zccm/lockstep/@clock/reached/evil/1")
        garbage = session.declare_publisher("zccm/lockstep/@clock")
        with pytest.raises(AdminError, match="ClockRunning"):
            ask(session, "zccm/lockstep/@clock/control", Ack, request=ClockCommand(action="start"))
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline:
            evil.put(ClockReached(t=0.0).encode()[0])
            garbage.put(b"\xff garbage")
            time.sleep(0.01)
    finally:
        session.close()
    _, err = launch.communicate(timeout=120)
    assert launch.returncode == 0, err[-2000:]
    ages = json.loads((tmp_path / "straggler.json").read_text())
    # the stranger froze nothing: 4 s at 20x is 80 s of sim time, over 500 ticks on a quiet
    # machine; on a busy one the lockstep clock slows to its slowest container (292 beside
    # two spinners), while a clock frozen by the stranger would stop within its first second
    assert len(ages) > 100
    assert "ignoring reports from evil/1" in err and "Traceback" not in err
    assert "dropped a tick that does not decode" in err


def test_wildcard_admin_queries_never_act(procs: Processes, tmp_path: Path, domain_port: int,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    from zccm.deploy.domain import Domain, open_session, settle
    from zccm.errors import AdminError
    from zccm.wire.protocol import StateReply, ask

    launch = procs.start("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path))
    session = open_session(Domain())
    try:
        wait_for(lambda: procs.active() == 3)
        settle(session)
        either = "UnknownOperation|NotOneKey"  # the servant and the restart both refuse
        for pattern, refusal in (("zccm/services/calculator/@admin/*", either),
                                 ("zccm/services/*/@admin/restart", "NotOneKey"),
                                 ("zccm/services/*/@admin/passivate", "NotOneKey")):
            with pytest.raises(AdminError, match=refusal):
                ask(session, pattern, StateReply, timeout=3.0)
        def three_replies() -> list:
            replies = [r for r in session.get("zccm/services/*/@admin/state", timeout=3.0)
                       if r.ok is not None]
            return replies if len(replies) == 3 else []

        replies = wait_for(three_replies)
        assert sorted(str(r.ok.key_expr) for r in replies) == [
            f"zccm/services/{name}/@admin/state" for name in ("calculator", "listener",
                                                              "talker")]
        assert all(StateReply.decode(r.ok.payload.to_bytes()) == StateReply(state="active")
                   for r in replies)
    finally:
        session.close()
    launch.send_signal(signal.SIGINT)
    launch.communicate(timeout=120)
    report = read_launch(tmp_path)
    assert all(i["restarts"] == 0 and i["state"] == "active"
               for i in report["instances"].values())


def test_pub_says_when_the_sink_dropped_the_message(procs: Processes, tmp_path: Path) -> None:
    launch = procs.start("launch", str(PLANS / "services.yaml"), "--out", str(tmp_path))
    wait_for(lambda: procs.active() == 3)
    dropped = procs.run("pub", "listener.count", '{"n": "many"}')
    assert dropped.returncode == 1 and "Traceback" not in dropped.stderr
    assert "listener dropped 1 of 1" in dropped.stderr and "invalid demo_components.Count" in \
        dropped.stderr
    accepted = procs.run("pub", "listener.count", '{"n": 7}')
    assert accepted.returncode == 0, accepted.stderr
    launch.send_signal(signal.SIGINT)
    launch.communicate(timeout=120)



def test_the_supervisor_knows_when_a_launch_cannot_finish() -> None:
    import io

    from zccm.deploy.plan import load_plan
    from zccm.launch.console import Display
    from zccm.launch.supervisor import Supervisor
    from zccm.wire.protocol import AdminEvent

    plan = load_plan(PLANS / "lockstep.yaml")
    names = plan.start_order()

    def state(name: str, value: str, text: str = "") -> AdminEvent:
        return AdminEvent(instance=name, node="n", kind="state", state=value, text=text)

    quiet = Display(io.StringIO())
    supervisor = Supervisor(plan, names, None, quiet)  # type: ignore[arg-type]
    for name in names:
        supervisor.handle(state(name, "active"))
    assert supervisor.blocked(["straggler"]) == ""
    supervisor.handle(state("ticker", "error", "tick(): boom"))  # the clock's source, too
    assert "ticker, the clock's source, is gone (tick(): boom)" in supervisor.blocked(
        ["straggler"])
    plan = load_plan(PLANS / "fault.yaml")
    supervisor = Supervisor(plan, plan.start_order(), None, quiet)  # type: ignore[arg-type]
    supervisor.handle(state("talker", "error", "tick(): boom"))
    assert supervisor.blocked(["listener"]).startswith("listener depends on talker")
    supervisor.handle(state("listener", "finished"))
    assert supervisor.blocked(["listener"]) == ""  # what finished is not undone


def test_replay_skips_channels_whose_topic_is_not_a_key(tmp_path: Path, domain_port: int,
                                                        capsys: pytest.CaptureFixture[str],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    path = tmp_path / "topics.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("n", "jsonschema", b'{"type": "object"}')
        for topic in ("bad//key", "zccm/x/a/ok", "zccm/x/$*/y", "**"):
            channel = writer.register_channel(topic, "json", schema)
            writer.add_message(channel, 1000, b'{"n": 1}', 1000)
        writer.finish()
    assert main(["replay", str(path), "--rate", "0"]) == 0
    err = capsys.readouterr().err
    assert "published 1 messages" in err and "Traceback" not in err
    assert err.count("not a key that can be published on") == 3


def test_the_robot_stops_when_its_commander_host_goes(procs: Processes, tmp_path: Path,
                                                      domain_port: int,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    from zccm.deploy.domain import Domain, open_session

    launch = procs.start("launch", str(PLANS / "watchdog.yaml"), "--out", str(tmp_path))
    session = open_session(Domain())
    poses: list[float] = []
    try:
        subscriber = session.declare_subscriber(
            "zccm/watchdog/pioneer/pose",
            lambda sample: poses.append(json.loads(sample.payload.to_bytes())["x"]))
        wait_for(lambda: len(poses) > 50 and poses[-1] > 0.1)  # it drives
        _, station = children_of(launch.pid)  # containers start in node order
        os.kill(station, signal.SIGKILL)
        at_kill = poses[-1]
        wait_for(lambda: len(poses) > 20 and poses[-1] == poses[-20] > at_kill)
        subscriber.undeclare()
    finally:
        session.close()
    # the last command came before the kill; after it the robot may hold it one watchdog
    assert poses[-1] - at_kill <= 0.3 * (1.0 + 0.2)
    launch.send_signal(signal.SIGINT)
    _, err = launch.communicate(timeout=120)
    assert "no command for 1 s: stopped (watchdog)" in err


# -- damaged files that claim more than they hold ------------------------------------------
def mcap_with_chunk(stated: int, compression: str, data: bytes) -> bytes:
    header = struct.pack("<BQ", 0x01, 8) + struct.pack("<I", 0) + struct.pack("<I", 0)
    name = compression.encode()
    body = struct.pack("<QQQII", 0, 0, stated, 0, len(name)) + name + \
        struct.pack("<Q", len(data)) + data
    return MAGIC + header + struct.pack("<BQ", 0x06, len(body)) + body


def zstd_zeros(size: int) -> bytes:
    import zstandard

    out = io.BytesIO()
    writer = zstandard.ZstdCompressor(level=1).stream_writer(out, closefd=False, size=size)
    block = bytes(64 << 20)
    for _ in range(size // len(block)):
        writer.write(block)
    writer.close()
    return out.getvalue()


def peak_of(argv: list[str]) -> tuple[int, str, float]:
    """A zccm command in a process of its own: exit code, stderr, peak memory in MB."""
    # VmHWM, not ru_maxrss: Linux keeps the rusage of the forked parent across exec
    script = ("import re, sys; from zccm.cli.main import main; code = main(sys.argv[1:]);"
              " status = open('/proc/self/status').read();"
              " print(re.search(r'VmHWM:\\s+(\\d+)', status).group(1), file=sys.stderr);"
              " sys.exit(code)")
    done = subprocess.run([sys.executable, "-c", script, *argv], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    *said, peak = done.stderr.strip().splitlines()
    return done.returncode, "\n".join(said), int(peak) / 1024


def test_lengths_a_file_states_are_checked_before_anything_is_allocated(tmp_path: Path) -> None:
    """81 bytes claiming a 2^45-byte chunk; a 64 KB zstd bomb stating its 2 GiB; one stating
    100 MB but unpacking to 2 GiB: each is read as far as it goes, in bounded memory."""
    bomb = zstd_zeros(2**31)
    cases = {"huge.mcap": MAGIC + struct.pack("<BQ", 0x06, 2**45) + bytes(64),
             "bomb.mcap": mcap_with_chunk(2**31, "zstd", bomb),
             "liar.mcap": mcap_with_chunk(100 << 20, "zstd", bomb)}
    assert len(cases["huge.mcap"]) == 81 and len(bomb) < 100_000
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        for argv in (["info", str(tmp_path / name)],
                     ["mcap", "recover", str(tmp_path / name), str(tmp_path / f"fixed-{name}")]):
            code, said, peak = peak_of(argv)
            assert code == 0 and "Traceback" not in said, (argv, said)
            assert peak < 600, (argv, f"{peak:.0f} MB")  # the budget: 256 MB a record
        assert (tmp_path / name).read_bytes() == data
        assert summarise(tmp_path / f"fixed-{name}").complete
    assert "2^45" not in summarise(tmp_path / "huge.mcap").problem  # said in bytes, plainly
    assert "more than the 268.4 MB a record may take" in summarise(tmp_path / "bomb.mcap").problem
    assert "unpacks to other than" in summarise(tmp_path / "liar.mcap").problem


def test_no_writer_destroys_its_input_by_any_path(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str],
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """The input by its name, by ./name, by a link, or by a link planted at the partial file
    of the output: every writer refuses, and the recording is as it was."""
    monkeypatch.chdir(tmp_path)
    source = tmp_path / "run.mcap"
    source.write_bytes((ROOT / "tests/data/recorded_v0_1.mcap").read_bytes())
    given = source.read_bytes()
    (tmp_path / "link.mcap").symlink_to(source)
    (tmp_path / "out.mcap.partial").symlink_to(source)
    refused = {
        ("mcap", "export", "--ros2", "run.mcap", "run.mcap"): "is the input run.mcap itself",
        ("mcap", "export", "--ros2", "run.mcap", "./run.mcap"): "is the input run.mcap itself",
        ("mcap", "export", "--ros2", "run.mcap", "link.mcap"): "is the input run.mcap itself",
        ("mcap", "recover", "run.mcap", "link.mcap"): "is the input run.mcap itself",
        ("mcap", "recover", "run.mcap", "out.mcap"): "out.mcap.partial exists",
        ("mcap", "export", "--ros2", "link.mcap", "out.mcap"): "out.mcap.partial exists",
    }
    for argv, expected in refused.items():
        assert main(list(argv)) == 2, argv
        err = capsys.readouterr().err
        assert expected in err and err.startswith("error: "), (argv, err)
        assert source.read_bytes() == given
    (tmp_path / "launch.json.partial").write_text("")  # a launch's outcome: refused up front
    assert main(["launch", str(PLANS / "services.yaml"), "--out", str(tmp_path)]) == 2
    assert "launch.json.partial exists" in capsys.readouterr().err
    assert main(["mcap", "recover", "link.mcap", "copy.mcap"]) == 0  # a link is read through
    assert summarise(tmp_path / "copy.mcap").complete and source.read_bytes() == given
    assert not (tmp_path / "copy.mcap.partial").exists()


def test_a_fifo_as_a_plan_is_refused_at_once(procs: Processes, tmp_path: Path) -> None:
    fifo = tmp_path / "plan.yaml"
    os.mkfifo(fifo)
    for argv in (["validate", str(fifo)], ["launch", str(fifo)],
                 ["validate", str(PLANS / "services.yaml"), "--domain", str(fifo)]):
        result = procs.run(*argv, timeout=30)  # a hang fails here
        assert result.returncode == 2 and "is a FIFO, not a regular file" in result.stderr


def test_text_from_a_file_reaches_the_terminal_escaped(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """A topic that would retitle the terminal and clear it is printed as its escapes."""
    path = tmp_path / "escapes.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("\x1b[2Jx", "jsonschema", b"{}")
        channel = writer.register_channel("zccm/x/\x1b]0;owned\x07a/b", "json", schema)
        writer.add_message(channel, 1, b"{}", 1)
        writer.finish()
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out
    assert "zccm/x/\\x1b]0;owned\\x07a/b" in out and "\\x1b[2Jx" in out
