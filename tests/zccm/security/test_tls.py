"""Two nodes over TLS on loopback, with certificates the test makes itself."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.conftest import PLANS, Processes, free_port, read_launch

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")


def make_certificates(folder: Path) -> None:
    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=folder, check=True, capture_output=True)

    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem",
        "-days", "2", "-subj", "/CN=zccm test CA")
    run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "node.key", "-out", "node.csr",
        "-subj", "/CN=localhost")
    (folder / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    run("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
        "-CAcreateserial", "-out", "node.pem", "-days", "2", "-extfile", "ext.cnf")


def test_a_plan_runs_over_tls(procs: Processes, tmp_path: Path) -> None:
    make_certificates(tmp_path)
    robot, station = free_port(), free_port()
    domain = tmp_path / "domain.yaml"
    domain.write_text(f"""
nodes:
  robot: {{listen: [tls/localhost:{robot}]}}
  station: {{listen: [tls/localhost:{station}], connect: [tls/localhost:{robot}]}}
tls: {{root_ca_certificate: ca.pem, listen_certificate: node.pem, listen_private_key: node.key}}
""")
    result = procs.run("launch", str(PLANS / "two_nodes.yaml"), "--domain", str(domain),
                       "--out", str(tmp_path / "out"), "--duration", "30")
    assert result.returncode == 0, result.stderr
    report = read_launch(tmp_path / "out")
    assert report["instances"]["listener"]["result"] == {"heard": 40}
    assert report["instances"]["caller"]["result"]["add"] == 5.0


def test_a_plan_runs_through_a_router_with_client_nodes(procs: Processes,
                                                        tmp_path: Path) -> None:
    port = free_port()
    domain = tmp_path / "domain.yaml"
    domain.write_text(f"""
mode: client
router: [tcp/127.0.0.1:{port}]
nodes: {{robot: {{}}, station: {{}}}}
""")
    router = procs.start("router", "--domain", str(domain))
    assert router.stderr is not None and "router ready" in router.stderr.readline()
    result = procs.run("launch", str(PLANS / "two_nodes.yaml"), "--domain", str(domain),
                       "--out", str(tmp_path / "out"), "--duration", "30")
    assert result.returncode == 0, result.stderr
    report = read_launch(tmp_path / "out")
    assert report["instances"]["listener"]["result"] == {"heard": 40}
    router.terminate()
    assert router.wait(10) == 0


def test_user_password_authentication_keeps_a_wrong_password_out(procs: Processes,
                                                                 tmp_path: Path) -> None:
    robot, station = free_port(), free_port()
    (tmp_path / "users.txt").write_text("lab:secret\n")

    def domain(name: str, password: str) -> Path:
        path = tmp_path / name
        path.write_text(f"""
usrpwd: {{user: lab, password: {password}, dictionary_file: users.txt}}
nodes:
  robot: {{listen: [tcp/127.0.0.1:{robot}]}}
  station: {{listen: [tcp/127.0.0.1:{station}], connect: [tcp/127.0.0.1:{robot}]}}
""")
        return path

    right = domain("domain.yaml", "secret")
    launch = procs.start("launch", str(PLANS / "adopt.yaml"), "--domain", str(right),
                         "--out", str(tmp_path / "out"), "--duration", "20")
    listed = ""
    for _ in range(20):
        listed = procs.run("list", "--domain", str(right)).stdout
        if "talker" in listed:
            break
    assert "talker" in listed
    wrong = procs.run("list", "--domain", str(domain("wrong.yaml", "guess")))
    assert wrong.returncode == 1 and "cannot reach the domain" in wrong.stderr
    launch.terminate()
    # its shutdown waits up to three leases for each answer: a refused client's link, being
    # closed, can hold the listeners' Zenoh runtime for its socket's linger (zenoh#1101)
    _, said = launch.communicate(timeout=120)
    assert launch.returncode == 130, said


def test_a_router_with_tls_and_the_plans_rules_carries_the_run_and_keeps_strangers_out(
        procs: Processes, tmp_path: Path) -> None:
    from zccm.security.certs import issue

    plain = tmp_path / "plain.yaml"
    plain.write_text(f"""
mode: client
router: [tcp/127.0.0.1:{free_port()}]
nodes: {{robot: {{}}, station: {{}}}}
""")
    certs = tmp_path / "certs"
    made = procs.run("certs", str(PLANS / "adopt.yaml"), "--domain", str(plain), "--out",
                     str(certs))
    assert made.returncode == 0, made.stderr
    issue(certs, "intruder")  # the right authority, but not in the plan
    domain = certs / "domain.yaml"
    assert "tls/127.0.0.1" in domain.read_text()
    router = procs.start("router", "--domain", str(domain))
    assert router.stderr is not None and "router ready" in router.stderr.readline()
    launch = procs.start("launch", str(PLANS / "adopt.yaml"), "--domain", str(domain),
                         "--out", str(tmp_path / "out"), "--duration", "25")

    def as_(identity: str, *args: str) -> subprocess.CompletedProcess[str]:
        tool = Processes(dict(procs.env, ZCCM_IDENTITY=identity))
        try:
            return tool.run(*args, "--domain", str(domain))
        finally:
            tool.close()

    heard = as_("operator", "echo", "zccm/adopt/talker/count", "--count", "1",
                "--timeout", "15")
    assert heard.returncode == 0 and '"n"' in heard.stdout, heard.stderr
    def inject(n: int) -> tuple[str, ...]:
        return ("pub", "zccm/adopt/listener/count", f'{{"n": {n}}}', "--type",
                "demo_components.Count")

    refusals = {
        "intruder: inject": as_("intruder", *inject(-1)),
        "intruder: read": as_("intruder", "echo", "zccm/adopt/talker/count", "--count", "1",
                              "--timeout", "3"),
        "robot: inject into the station": as_("robot", *inject(-2)),
        "station: reconfigure the talker": as_("station", "config", "set", "adopt/talker",
                                               "rate", "1"),
    }
    for what, result in refusals.items():
        print(f"{what}: exit {result.returncode}: {result.stderr.strip()}")
        assert result.returncode == 1, (what, result.stdout, result.stderr)
        assert "Traceback" not in result.stderr and "published" not in result.stderr, what
    # the operator's own injection goes through the router to the listener
    injected = as_("operator", *inject(-3))
    assert injected.returncode == 0, injected.stderr
    _, err = launch.communicate(timeout=60)
    assert launch.returncode == 0, err
    heard = json.loads((tmp_path / "out" / "listener.json").read_text())
    assert -3 in heard and -1 not in heard and -2 not in heard
    assert len(heard) > 100  # the talker's counts went on arriving through the router
    router.terminate()
    assert router.wait(10) == 0
