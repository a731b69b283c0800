"""How many sessions this machine's embedded domain holds, from the kernel's socket table.

Every process of the embedded domain but the first connects once to the well-known
loopback port (zccm/deploy/domain.py). So the established connections to that port are the
sessions a newcomer must be linked to before it has joined: one per connection (its own
among them stands for the first process, which does not connect to itself). The count
depends on no timing: on a loaded machine linking takes longer, the count stays right.
"""

from __future__ import annotations

from pathlib import Path

TCP_TABLE = Path("/proc/net/tcp")
ESTABLISHED = "01"
LOOPBACK = "0100007F"  # 127.0.0.1 as the kernel's table writes it


def sessions_on(port: int, table: str | None = None) -> int | None:
    """The established connections to 127.0.0.1:``port``, counted from their connecting
    side; None where the table cannot be read (not Linux)."""
    if table is None:
        try:
            table = TCP_TABLE.read_text()
        except OSError:
            return None
    count = 0
    for row in table.splitlines()[1:]:
        fields = row.split()
        if len(fields) < 4 or fields[3] != ESTABLISHED:
            continue
        address, _, remote_port = fields[2].partition(":")
        if address == LOOPBACK and remote_port and int(remote_port, 16) == port:
            count += 1
    return count
