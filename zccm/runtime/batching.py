"""Batches: pushes on one port that come faster than a put per message travel as one sample.

A Zenoh put from Python costs more than a small message's typed push does in all, so a
source that pushes in a burst spends most of its time in puts. A ``Batcher`` puts a push
alone unless it comes in a burst: the port's last ``RUN`` pushes each within ``WINDOW_NS``
of the one before (a lone message, the latency case, and a short burst are never held
back). Such a push opens a batch, which is put when it is full, at the port's next push
past its deadline, when the instance's step that pushed it ends (a handler's wake, a timer
firing, a call: before the call's reply), or by the ``Flusher`` thread for pushes outside a
step (a ``run()`` script, a thread of the component's own): at its deadline (``WINDOW_NS``
after it opened), or up to ``LONGEST_LOOK_NS`` later while the sender keeps putting its own
batches (``Batcher.on_timer``). Large messages are never batched. Order is kept: a message
put alone first puts the batch before it, and one lock orders the sender's puts with the
flusher's.

The wire form is in zccm/wire/batch.py.
"""

from __future__ import annotations

import contextlib
import ctypes
import heapq
import itertools
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from zccm.runtime.counters import Counters
from zccm.wire.batch import RECORD_SIZE, batch_encoding, pack_batch

if TYPE_CHECKING:
    pass

WINDOW_NS = 50_000  # a push this soon after the previous one is part of a burst
RUN = 16  # pushes of a burst that go alone before the next are held: a short burst is
# not held back at all, each of its messages on its way while the next is pushed
MOST_RECORDS = 256
MOST_BYTES = 64 * 1024  # a Zenoh transport batch
LARGEST = 16 * 1024  # a message larger than this is always put alone
LONGEST_LOOK_NS = 500_000  # the flusher's longest wait on a sender that puts its own batches
PR_SET_TIMERSLACK = 29  # prctl(2): the calling thread's timer slack, in ns

Put = Callable[..., None]  # zenoh.Publisher.put: (payload, attachment=..., encoding=...)


class Batcher:
    """The pushes of one publisher: alone, or in a batch while they come in a burst."""

    def __init__(self, put: Put, encoding: str, flusher: Flusher, counters: Counters,
                 opened: list[Batcher]) -> None:
        """``opened``: the instance's list of batchers with a batch open, which the end of
        its step flushes (``flush_opened``); this one adds itself when it opens one."""
        self._put = put
        self._batch_encoding = batch_encoding(encoding)
        self._flusher = flusher
        self._counters = counters
        self._opened = opened
        self._lock = threading.Lock()
        # taken by its methods, not a with block: half the cost, paid by every held push
        self._acquire, self._release = self._lock.acquire, self._lock.release
        self._records: list[tuple[bytes, bytes]] = []
        self._bytes = 0
        self._deadline = 0
        self._previous = -WINDOW_NS  # wall ns of the last push: none yet
        self._run = 0  # pushes in a row, each within WINDOW_NS of the one before
        self._armed = False  # the flusher will look at this batcher (on_timer)
        self._look = WINDOW_NS  # how long the flusher waits before looking again
        self._put_itself = False  # a batch was put without the flusher since it last looked

    def push(self, payload: bytes, attachment: bytes, wall_ns: int) -> None:
        """A push put alone with nothing held takes no lock: the records it checks are only
        emptied after their put, so a batch being put makes it wait its turn below. Pushes
        from two threads at once have no order to keep, and only share the burst count."""
        run = self._run = self._run + 1 if wall_ns - self._previous < WINDOW_NS else 0
        self._previous = wall_ns
        size = len(payload) + len(attachment)
        if not self._records and (run < RUN or size > LARGEST):
            self._put(payload, attachment=attachment)
            return
        self._acquire()
        try:
            records = self._records
            if size > LARGEST or not (records or run >= RUN):
                if records:
                    self._flush()
                self._put(payload, attachment=attachment)
                return
            records.append((attachment, payload))
            self._bytes += size + RECORD_SIZE
            if len(records) == 1:
                if self not in self._opened:  # once: a thread of the component's own
                    self._opened.append(self)  # opens batches outside any step
                self._deadline = wall_ns + WINDOW_NS
                if not self._armed:
                    self._armed = self._flusher.due(self, self._deadline)
                    if not self._armed:  # the flusher is closed
                        self._flush()
            elif (len(records) >= MOST_RECORDS or self._bytes >= MOST_BYTES
                  or wall_ns >= self._deadline):
                self._flush()
        finally:
            self._release()

    def on_timer(self, now: int, closing: bool = False) -> int | None:
        """The flusher's look: when to look again, or None once nothing is held. A sender
        that puts its own batches (at its next push past a deadline, at a step's end) is
        looked at half as often each time, up to LONGEST_LOOK_NS: a thread woken for every
        batch of a long burst cost the sender a quarter of its pushes. So the last batch of
        a burst from outside a step goes at most that long after its deadline."""
        with self._lock:
            if self._records and not closing:
                if self._put_itself:
                    self._put_itself = False
                    self._look = min(2 * self._look, LONGEST_LOOK_NS)
                    return max(self._deadline, now + self._look)
                if self._deadline > now:
                    return self._deadline
            if self._records:
                self._flush()
            self._armed, self._put_itself, self._look = False, False, WINDOW_NS
            return None

    def flush(self) -> None:
        """Put what is held now: a step of the instance ended, or the publisher closes."""
        if not self._records:  # the common case, without the lock: a batch a push opens
            return  # meanwhile is armed with the flusher
        with self._lock:
            if self._records:
                self._flush()

    def _flush(self) -> None:
        records = self._records
        if len(records) == 1:  # a batch of one is put as the message itself
            attachment, payload = records[0]
            self._put(payload, attachment=attachment)
        else:
            self._put(pack_batch(records), encoding=self._batch_encoding)
            self._counters.batches += 1
        self._records, self._bytes, self._put_itself = [], 0, True


def flush_opened(opened: list[Batcher]) -> None:
    """Put the batches an instance's step opened. A batch opened by another thread while
    this runs is left to the flusher, never lost: a batcher with a batch open is armed."""
    while opened:
        opened.pop().flush()


class Flusher:
    """The thread that puts a batch when its source has gone quiet; one per container. It
    holds one look per batcher with a batch open (``Batcher.on_timer``). A look may wait for
    the interpreter's switch interval (5 ms) when the sending thread keeps Python busy
    without pushing again."""

    def __init__(self) -> None:
        self._due: list[tuple[int, int, Batcher]] = []  # (look at, ns; tie-break; batcher)
        self._order = itertools.count()
        self._wake = threading.Condition()
        self._closed = False
        self._thread: threading.Thread | None = None

    def due(self, batcher: Batcher, at: int) -> bool:
        """Look at ``batcher`` at ``at`` (ns); False once closed: the batcher then puts its
        batch itself."""
        with self._wake:
            if self._closed:
                return False
            order = next(self._order)
            heapq.heappush(self._due, (at, order, batcher))
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="zccm-flush",
                                                daemon=True)
                self._thread.start()
            elif self._due[0][1] == order:  # earlier than the look the thread waits for
                self._wake.notify()
            return True

    def _run(self) -> None:
        _exact_timers()
        while True:
            with self._wake:
                while not self._due and not self._closed:
                    self._wake.wait()
                if not self._due:  # closed, and nothing left to put
                    return
                at, _, batcher = self._due[0]
                now = time.time_ns()
                if at > now and not self._closed:
                    self._wake.wait((at - now) / 1e9)
                    continue
                heapq.heappop(self._due)
                closing = self._closed
            # never under the condition: the sender takes the batcher's lock, then this one
            again = batcher.on_timer(now, closing)
            if again is not None and not self.due(batcher, again):
                batcher.on_timer(now, closing=True)  # closed meanwhile: put it now

    def close(self) -> None:
        """Put what is due at once and end the thread."""
        with self._wake:
            self._closed = True
            self._wake.notify()
        if self._thread is not None:
            self._thread.join(5.0)


def _exact_timers() -> None:
    """Ask Linux to wake this thread on time: its default timer slack (50 µs) alone would
    double a batch's wait."""
    with contextlib.suppress(OSError):  # not Linux: the default slack
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_TIMERSLACK, 1000)
