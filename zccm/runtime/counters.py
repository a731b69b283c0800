"""What one instance did, counted where it happens and read by `zccm info` and launch.json."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Counters:
    """What an instance did; plain ints, since the delivery path adds to them per event."""

    received: int = 0
    sent: int = 0
    dropped: int = 0
    errors: int = 0
    calls: int = 0
    overruns: int = 0
    superseded: int = 0  # events a latest-only sink skipped for a newer one
    shm_sent: int = 0  # payloads put through shared memory (zccm/runtime/shm.py)
    shm_fallbacks: int = 0  # large payloads that went over the network instead, and why
    batches: int = 0  # samples that carried several of the sent messages (zccm/wire/batch.py)
    link_dropped: int = 0  # events a connection's ``drop`` took away (zccm/runtime/link_effects.py)
