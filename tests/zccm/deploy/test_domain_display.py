"""Domain files and the launcher's display, without launching anything."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from tests.conftest import ROOT
from zccm.deploy.domain import load_domain
from zccm.errors import PlanError
from zccm.launch.console import Display


def test_the_shipped_domain_file_loads() -> None:
    domain = load_domain(ROOT / "deployments" / "domain_loopback.yaml")
    assert not domain.embedded
    assert domain.endpoints_for("robot") == (["tcp/127.0.0.1:7451"], [])
    assert domain.endpoints_for("station") == (["tcp/127.0.0.1:7452"], ["tcp/127.0.0.1:7451"])
    listen, connect = domain.endpoints_for(None)  # a tool of the domain reaches every node
    assert listen == [] and set(connect) == {"tcp/127.0.0.1:7451", "tcp/127.0.0.1:7452"}
    # both listen on this machine's loopback; a node the file does not place runs anywhere
    assert domain.is_here("robot") and domain.is_here("station") and domain.is_here("arm")


def test_domain_errors_name_file_line_and_key(tmp_path: Path) -> None:
    path = tmp_path / "domain.yaml"
    path.write_text("mode: client\nnodes:\n  robot: {listen: [tcp/127.0.0.1:1], colour: red}\n"
                    "tls:\n  root_ca_certificate: missing-ca.pem\n")
    with pytest.raises(PlanError) as caught:
        load_domain(path)
    assert any(":3:" in p and "nodes.robot.colour: unknown key" in p
               for p in caught.value.problems)
    path.write_text("mode: client\ntls:\n  root_ca_certificate: missing-ca.pem\n")
    with pytest.raises(PlanError) as caught:
        load_domain(path)
    text = "\n".join(caught.value.problems)
    assert "domain.yaml:3:" in text and "file not found: missing-ca.pem" in text
    assert "client mode needs a 'router' endpoint" in text


def test_tls_settings_reach_the_zenoh_config(tmp_path: Path) -> None:
    (tmp_path / "ca.pem").write_text("x")
    path = tmp_path / "domain.yaml"
    path.write_text("nodes:\n  a: {listen: [tls/localhost:7460]}\n"
                    "tls: {root_ca_certificate: ca.pem, enable_mtls: true}\n")
    settings = load_domain(path).settings()
    assert settings["transport/link/tls/root_ca_certificate"] == str(tmp_path / "ca.pem")
    assert settings["transport/link/tls/enable_mtls"] is True
    assert settings["scouting/multicast/enabled"] is False


NETWORK = ("nodes:\n  robot: {listen: [tcp/192.0.2.10:7447]}\n"
           "  station: {listen: [tcp/192.0.2.20:7447], connect: [tcp/192.0.2.10:7447]}\n")


def test_a_domain_on_the_network_needs_mutual_tls_or_says_it_is_insecure(
        tmp_path: Path) -> None:
    path = tmp_path / "domain.yaml"
    path.write_text(NETWORK)
    with pytest.raises(PlanError) as caught:
        load_domain(path)
    text = "\n".join(caught.value.problems)
    assert "domain.yaml:2:20: nodes.robot.listen[0]: tcp/192.0.2.10:7447: a link over the " \
           "network without mutual TLS" in text
    assert "nodes.station.connect[0]" in text and "may drive the robots" in text
    assert "zccm certs PLAN --domain" in text and "insecure: true" in text
    assert load_domain(path, plain=True).warnings() == []  # as `zccm certs` reads it
    path.write_text("insecure: true\n" + NETWORK)
    warning, = load_domain(path).warnings()
    assert "tcp/192.0.2.10:7447, tcp/192.0.2.20:7447 may drive the robots" in warning
    # TLS without client certificates, or a plain link beside TLS ones, is still open
    (tmp_path / "ca.pem").write_text("x")
    path.write_text("nodes:\n  robot: {listen: [tls/192.0.2.10:7447, tcp/192.0.2.10:7448]}\n"
                    "tls: {root_ca_certificate: ca.pem, enable_mtls: true}\n")
    with pytest.raises(PlanError, match=r"listen\[1\]: tcp/192.0.2.10:7448"):
        load_domain(path)
    path.write_text("nodes:\n  robot: {listen: [tls/192.0.2.10:7447]}\n"
                    "tls: {root_ca_certificate: ca.pem}\n")
    with pytest.raises(PlanError, match=r"listen\[0\]: tls/192.0.2.10:7447"):
        load_domain(path)
    path.write_text("nodes:\n  robot: {listen: [tls/192.0.2.10:7447]}\n"
                    "tls: {root_ca_certificate: ca.pem, enable_mtls: true}\n")
    assert load_domain(path).warnings() == []
    # loopback and Unix sockets reach this machine only
    path.write_text("nodes:\n  a: {listen: [tcp/127.0.0.2:7447, 'tcp/[::1]:7448', "
                    "tcp/localhost:7449, unixsock-stream/z.sock]}\n")
    assert load_domain(path).exposed() == []


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_a_bar_on_a_terminal_and_plain_lines_otherwise() -> None:
    terminal = FakeTerminal()
    display = Display(terminal)
    display.progress("explorer", 5, 10, "stage 2")
    display.line("a log line")
    display.progress("explorer", 10, 10, "stage 2")
    text = terminal.getvalue()
    assert "[" in text and "#" in text and " 50.0% 5/10 stage 2" in text
    assert "a log line\n" in text and "100.0% 10/10" in text and "\x1b[2K" in text
    plain = io.StringIO()
    display = Display(plain)
    for done in range(11):
        display.progress("explorer", done, 10, "stage 2")
    lines = plain.getvalue().splitlines()
    assert lines[0] == "progress explorer: 0/10 (0%) stage 2"
    assert lines[-1] == "progress explorer: 10/10 (100%) stage 2" and len(lines) == 11
