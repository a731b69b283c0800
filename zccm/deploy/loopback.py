"""How many sessions this machine's embedded domain holds, from the kernel's socket tables.

Every process of the embedded domain but the first connects to the well-known loopback port
(zccm/deploy/domain.py). So the processes that hold an established connection to that port
are the sessions a newcomer must be linked to before it has joined: one per process (its own
among them stands for the first process, which does not connect to itself). The count
depends on no timing: on a loaded machine linking takes longer, the count stays right.

Other processes are counted, not their connections: under load a peer dials a second link
while its first still stands, and for a while the kernel holds both (7 connections were seen
for 4 sessions). Every zccm process holds one session. This process's own connections
count one each, since a script or a test may open several sessions in one process.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

TCP_TABLE = Path("/proc/net/tcp")
PROC = Path("/proc")
ESTABLISHED = "01"
LOOPBACK = "0100007F"  # 127.0.0.1 as the kernel's table writes it


def connections_to(port: int, table: str) -> list[str]:
    """The socket inodes of the established connections to 127.0.0.1:``port``, from their
    connecting side."""
    inodes = []
    for row in table.splitlines()[1:]:
        fields = row.split()
        if len(fields) < 10 or fields[3] != ESTABLISHED:
            continue
        address, _, remote_port = fields[2].partition(":")
        if address == LOOPBACK and remote_port and int(remote_port, 16) == port:
            inodes.append(fields[9])
    return inodes


class SocketOwners:
    """The process that holds each socket inode, where it can be read (a socket of another
    user's process, or of one that ended meanwhile, is left out). Owners once found are
    kept, so a tool that counts at every pass reads the processes' descriptors only when a
    connection is new."""

    def __init__(self, proc: Path = PROC) -> None:
        self.proc = proc
        self.known: dict[str, int] = {}

    def __call__(self, inodes: Iterable[str]) -> dict[str, int]:
        current = set(inodes)
        self.known = {inode: pid for inode, pid in self.known.items() if inode in current}
        wanted = {f"socket:[{inode}]": inode for inode in current - self.known.keys()}
        if wanted:
            self.known.update(self._search(wanted))
        return dict(self.known)

    def _search(self, wanted: dict[str, str]) -> dict[str, int]:
        found: dict[str, int] = {}
        for entry in self.proc.iterdir():
            if not entry.name.isdigit():
                continue
            try:
                descriptors = os.listdir(entry / "fd")
            except OSError:
                continue
            for descriptor in descriptors:
                try:
                    target = os.readlink(entry / "fd" / descriptor)
                except OSError:
                    continue
                if target in wanted:
                    found[wanted[target]] = int(entry.name)
            if len(found) == len(wanted):
                break
        return found


def sessions_on(port: int, *, table: str | None = None,
                owners: Callable[[Iterable[str]], dict[str, int]] | None = None
                ) -> int | None:
    """The sessions connected to 127.0.0.1:``port``: one per other process, one per
    connection of this process and of a connection whose owner cannot be read. None where
    the table cannot be read (not Linux)."""
    if table is None:
        try:
            table = TCP_TABLE.read_text()
        except OSError:
            return None
    inodes = connections_to(port, table)
    held = (owners or SocketOwners())(inodes)
    others = {pid for pid in held.values() if pid != os.getpid()}
    return len(others) + sum(1 for inode in inodes if held.get(inode, os.getpid()) == os.getpid())
