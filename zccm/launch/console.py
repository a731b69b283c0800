"""What `zccm launch` shows: log lines, and progress bars on a terminal (plain lines otherwise).

If the stream goes away (the reader of a pipe died), the display falls silent and the launch
goes on to shut everything down: losing the screen must not leave processes running.
"""

from __future__ import annotations

import shutil
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO


class Display:
    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self._lock = threading.Lock()
        self._bars: dict[str, str] = {}
        self._last_plain: dict[str, tuple[int, str]] = {}
        self._drawn = 0
        self.gone = False

    @contextmanager
    def _writing(self) -> Iterator[bool]:
        """Yields whether to write; a stream that fails is not written to again."""
        with self._lock:
            try:
                yield not self.gone
            except (OSError, ValueError):  # a broken pipe, a closed file
                self.gone = True

    def line(self, text: str) -> None:
        with self._writing() as live:
            if not live:
                return
            self._clear()
            self.stream.write(text + "\n")
            self._draw()
            self.stream.flush()

    def progress(self, instance: str, done: float, total: float, text: str) -> None:
        fraction = 0.0 if total <= 0 else max(0.0, min(1.0, done / total))
        with self._writing() as live:
            if not live:
                return
            if self.tty:
                width = max(10, min(40, shutil.get_terminal_size().columns - 50))
                filled = round(fraction * width)
                bar = "#" * filled + "-" * (width - filled)
                self._bars[instance] = (f"{instance:>12} [{bar}] {fraction * 100:5.1f}% "
                                        f"{_count(done)}/{_count(total)} {text}")[:120]
                self._clear()
                self._draw()
            else:
                decile = int(fraction * 10)
                if self._last_plain.get(instance) != (decile, text):
                    self._last_plain[instance] = (decile, text)
                    self.stream.write(f"progress {instance}: {_count(done)}/{_count(total)}"
                                      f" ({fraction * 100:.0f}%) {text}\n")
            self.stream.flush()

    def end_progress(self, instance: str) -> None:
        with self._writing() as live:
            if not live:
                return
            self._clear()
            self._bars.pop(instance, None)
            self._draw()
            self.stream.flush()

    def _clear(self) -> None:
        if self.tty and self._drawn:
            # the cursor controls go under an escaping stream (zccm/cli/terminal.py)
            controls = getattr(self.stream, "controls", self.stream)
            controls.write("\x1b[2K\r" + "\x1b[1A\x1b[2K\r" * (self._drawn - 1))
            self._drawn = 0

    def _draw(self) -> None:
        if self.tty and self._bars:
            self.stream.write("\n".join(self._bars.values()))
            self._drawn = len(self._bars)


def _count(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:.1f}"
