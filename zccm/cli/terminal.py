"""What zccm prints passes through here: text from the wire or a file (a key, a type name, a
log line of a remote container) may hold escape sequences, and a terminal would obey them
(retitle the window, hide text, move the cursor over earlier lines). Every control character
but newline and tab is written as its escape, ``\\x1b``; zccm's own cursor controls (the
launch's progress bars) go to ``controls``, the stream underneath."""

from __future__ import annotations

import io
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO, cast

KEPT = {"\n", "\t"}
ESCAPES = {code: f"\\x{code:02x}" for code in (*range(0x20), *range(0x7f, 0xa0))
           if chr(code) not in KEPT}


def printable(text: str) -> str:
    return text.translate(ESCAPES)


class SafeText(io.TextIOBase):
    """A text stream that escapes control characters on their way to ``controls``."""

    def __init__(self, controls: TextIO) -> None:
        super().__init__()
        self.controls = controls

    def write(self, text: str) -> int:
        self.controls.write(printable(text))
        return len(text)

    def flush(self) -> None:
        self.controls.flush()

    def isatty(self) -> bool:
        return self.controls.isatty()

    def fileno(self) -> int:
        return self.controls.fileno()

    @property
    def encoding(self) -> str:  # type: ignore[override]
        return self.controls.encoding


@contextmanager
def escaped_output() -> Iterator[None]:
    """stdout and stderr escaped while the block runs (a command), as they were after it."""
    before = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = cast(TextIO, SafeText(before[0])), cast(TextIO, SafeText(before[1]))
    try:
        yield
    finally:
        sys.stdout, sys.stderr = before
