"""Counting the embedded domain's sessions from the kernel's socket table, and a tool's
session joining all of them before it asks anything."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from tests.conftest import wait_for
from zccm.deploy.domain import Domain, join, open_session
from zccm.deploy.loopback import SocketOwners, sessions_on

TABLE = """\
  sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid  timeout inode
   0: 0100007F:1D17 00000000:0000 0A 00000000:00000000 00:00000000 00000000     0        0 1 1
   1: 0100007F:9C40 0100007F:1D17 01 00000000:00000000 00:00000000 00000000     0        0 2 1
   2: 0100007F:1D17 0100007F:9C40 01 00000000:00000000 00:00000000 00000000     0        0 3 1
   3: 0100007F:9C41 0100007F:1D17 01 00000000:00000000 00:00000000 00000000     0        0 4 1
   4: 0100007F:9C42 0100007F:1D17 06 00000000:00000000 00:00000000 00000000     0        0 0 1
   5: 0A000002:9C43 0A000001:1D17 01 00000000:00000000 00:00000000 00000000     0        0 5 1
"""


def test_the_connections_to_the_port_are_counted_from_their_connecting_side() -> None:
    # the listener (0), the hub's side of a link (2), a closing one (4) and another
    # address (5) are not sessions of the embedded domain on port 7447 (0x1D17)
    assert sessions_on(7447, table=TABLE, owners=lambda inodes: {}) == 2
    assert sessions_on(7448, table=TABLE) == 0


def test_a_process_with_two_links_to_the_port_counts_once() -> None:
    assert sessions_on(7447, table=TABLE, owners=lambda inodes: {"2": 10, "4": 10}) == 1
    assert sessions_on(7447, table=TABLE, owners=lambda inodes: {"2": 10, "4": 11}) == 2
    assert sessions_on(7447, table=TABLE, owners=lambda inodes: {"2": os.getpid(),
                                                           "4": os.getpid()}) == 2
    with socket.create_server(("127.0.0.1", 0)) as server:
        port = server.getsockname()[1]
        with socket.create_connection(("127.0.0.1", port)), \
                socket.create_connection(("127.0.0.1", port)):
            # this process's own connections count one each: it may hold several sessions
            owners = SocketOwners()
            assert sessions_on(port, owners=owners) == 2
            assert set(owners.known.values()) == {os.getpid()}
        holder = subprocess.Popen(
            [sys.executable, "-c", "import socket, sys, time\n"
             f"links = [socket.create_connection(('127.0.0.1', {port})) for _ in range(2)]\n"
             "print('linked', flush=True); time.sleep(30)"], stdout=subprocess.PIPE, text=True)
        try:
            assert holder.stdout is not None and holder.stdout.readline() == "linked\n"
            assert sessions_on(port) == 1  # another process's two links are one session
        finally:
            holder.kill()
            holder.wait()


def test_a_joining_session_is_linked_to_every_other_before_it_returns(
        domain_port: int, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ZCCM_PORT", str(domain_port))
    others = [open_session(Domain()) for _ in range(4)]  # the first one takes the port
    try:
        # a second link, dialled while the first still stands, counts until it closes
        # here, where all are this process's: settled, it is one per session
        wait_for(lambda: sessions_on(domain_port) == 3, timeout=30,
                 describe=lambda: f"{sessions_on(domain_port)} connections")
        tool = open_session(Domain(), hub=False)
        try:
            assert join(tool, Domain()) == 0
            assert len(list(tool.info.peers_zid())) == 4  # every one, not only the first
        finally:
            tool.close()
    finally:
        for session in others:
            session.close()
