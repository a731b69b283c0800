"""Two nodes over TLS on loopback, with certificates the test makes itself."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from .conftest import PLANS, Processes, free_port, read_launch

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
    launch.communicate(timeout=30)
