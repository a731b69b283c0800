"""Shared memory for large payloads between the processes of one host.

A publisher of a blob type (frames) whose plan has a sink on the same host puts its large
payloads through a Zenoh shared-memory pool of its own instead of the network: the bytes are
copied once into the pool, and every subscriber of this host reads them from there. Zenoh
itself carries the payload over the network to a subscriber that cannot map the pool (another
host), so the choice is never wrong, only, for remote-only sinks, one copy too many.

The pool holds ``frames_in_flight`` payloads of the largest size the publisher declared
(``EventSource(..., max_bytes=...)``) or has sent: what the sinks' channels can hold, plus the
one being written and the one on the way. Zenoh's own transport pool (16 MiB) cannot take a
5K frame and falls back to the network without a word. Here a payload for which no pool can
be made, or that finds the pool full for longer than ``PATIENCE``, goes over the network
*counted* (``shm_fallbacks``) and *logged* (the first time and every 1000th, with why).
"""

from __future__ import annotations

import ctypes
import logging
import time
from collections.abc import Callable

import zenoh
from zenoh import shm

from zccm.runtime.counters import Counters

log = logging.getLogger("zccm.shm")
THRESHOLD = 64 * 1024  # smaller payloads cost more to place in the pool than to send
PATIENCE = 1.0  # s a full pool is waited on (sinks still hold the frames) before the network
POLL = 0.0002  # s between tries on a full pool: at 1 ms a 5K stream lost a quarter of its rate
POLICY = shm.GarbageCollect(shm.Defragment())
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD, M_ARENA_MAX = -1, -3, -8  # mallopt's (malloc.h)
MMAP_THRESHOLD = 256 << 20  # blocks below it come from the heap, freed ones reused
PAGE = 4096


class SharedMemory:
    """One publisher's pool, made at its first large payload and grown when one outgrows it."""

    def __init__(self, key: str, frames_in_flight: int, counters: Counters,
                 *, declared_bytes: Callable[[], int | None] = lambda: None) -> None:
        self.key = key
        self.frames_in_flight = frames_in_flight
        self.counters = counters
        self.declared_bytes = declared_bytes
        self.chunk = 0  # the largest payload the pool is sized for
        self._provider: shm.ShmProvider | None = None
        # pools outgrown: kept, since frames of theirs may still be on their way to a sink
        # (dropping a pool loses them); growth at least doubles, so they stay few
        self._outgrown: list[shm.ShmProvider] = []
        # the smallest payload no pool could be made for, and why: from it on, the network
        self._refused, self._why_refused = 0, ""
        self._fallbacks: dict[str, int] = {}

    def load(self, payload: bytes) -> shm.ZShmMut | bytes:
        """The payload in the pool, or the payload itself (small, or a counted fallback)."""
        size = len(payload)
        if size < THRESHOLD:
            return payload
        refused = 0 < self._refused <= size
        if refused or (size > self.chunk and not self._grow(size)):
            return self._fallback(payload, self._why_refused)
        chunk = self._alloc(size)
        if chunk is None:
            return self._fallback(payload, f"the pool of {self._pool_mib()} is full (its"
                                           f" {self.frames_in_flight} frames are still held by"
                                           f" sinks after {PATIENCE:g} s)")
        chunk[0:size] = payload
        self.counters.shm_sent += 1
        return chunk

    def _alloc(self, size: int) -> shm.ZShmMut | None:
        assert self._provider is not None
        deadline = time.monotonic() + PATIENCE
        while True:
            try:
                return self._provider.alloc(size, POLICY)
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    return None
                time.sleep(POLL)

    def _grow(self, size: int) -> bool:
        """A pool for ``frames_in_flight`` payloads of ``size``, the declared bound, or twice
        the old pool's, whichever is largest."""
        chunk = max(size, self.declared_bytes() or 0, 2 * self.chunk)
        try:
            provider = shm.ShmProvider.default_backend(self._pool_bytes(chunk))
        except zenoh.ZError as exc:
            self._refused = size
            self._why_refused = (f"no shared-memory pool of {_mib(self._pool_bytes(chunk))}"
                                 f" ({exc}; is /dev/shm large enough?)")
            log.warning("%s: %s: payloads of %s and more go over the network", self.key,
                        self._why_refused, _mib(size))
            return False
        if self._provider is not None:
            self._outgrown.append(self._provider)
        self._provider = provider
        if self.chunk:
            log.info("%s: a payload of %s outgrew the pool; now %s", self.key, _mib(size),
                     self._pool_mib(chunk))
        self.chunk = chunk
        return True

    def _fallback(self, payload: bytes, reason: str) -> bytes:
        self.counters.shm_fallbacks += 1
        seen = self._fallbacks.get(reason, 0) + 1
        self._fallbacks[reason] = seen
        if seen == 1 or seen % 1000 == 0:
            log.warning("%s: a payload of %s went over the network, not shared memory: %s"
                        " (%d so far)", self.key, _mib(len(payload)), reason, seen)
        return payload

    def _pool_bytes(self, chunk: int) -> int:
        """Each payload in whole pages, and a page for the pool's own bookkeeping: without
        them a pool of n payloads takes n - 1."""
        return self.frames_in_flight * -(-chunk // PAGE) * PAGE + PAGE

    def _pool_mib(self, chunk: int | None = None) -> str:
        return _mib(self._pool_bytes(chunk or self.chunk))


def reuse_freed_frames() -> None:
    """Keep freed frame buffers in the heap for the next frame, in a process that receives
    frames: glibc maps every block above 32 MiB afresh and unmaps it when freed, so each 5K
    frame (44 MB) paid 11,000 page faults on arrival. Measured: a 5K frame's copy out of the
    pool from 29.5 ms to 10.9 ms (tools/bench/frame_copy.py).

    Threads share glibc's main heap, too: a thread of its own arena keeps its blocks in
    heaps of at most 64 MiB, each unmapped once empty, so a sink's pump that landed in one
    took every frame in fresh memory again (5K at 55-61 frames/s instead of 140-150, in about
    half of the benchmark's rounds). A thread keeps the arena of its first allocation, so
    this is called before the process opens its session, whose threads come first."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc: nothing to tune
        return
    libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)
    libc.mallopt(M_TRIM_THRESHOLD, 2 * MMAP_THRESHOLD)
    libc.mallopt(M_ARENA_MAX, 1)


def _mib(size: int) -> str:
    return f"{size / (1 << 20):.1f} MiB"
