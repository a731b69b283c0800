"""The one rule for the files zccm reads and writes, so that no command can destroy its input.

Inputs are regular files (a FIFO, a device or a socket is refused before it is opened for
reading, so it can neither hang nor read without end) and small ones are read with their
bound itself: at most the limit plus one byte. An output is refused when it is the same file
as one of the command's inputs (by device and inode, links resolved), when it exists and is not
a regular file, or when its partial file exists. Outputs are written to ``NAME.partial``,
created exclusively (never through a link planted there), and renamed onto NAME only when
complete, so a failure leaves the old NAME as it was.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from zccm.errors import UsageError

PARTIAL_SUFFIX = ".partial"
KINDS = {stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a character device",
         stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket", stat.S_IFDIR: "a folder"}


class FileRuleError(UsageError):
    """A path a command may not read or write as given."""


def kind_of(mode: int) -> str:
    return KINDS.get(stat.S_IFMT(mode), "not a regular file")


def regular_input(path: Path | str, what: str) -> Path:
    """``path`` if it is a regular file (after its links), else an error naming what it is."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise FileRuleError(f"{what} {path}: no such file") from None
    except OSError as exc:
        raise FileRuleError(f"{what} {path}: cannot read: {exc.strerror}") from None
    except ValueError:  # a NUL in the name
        raise FileRuleError(f"{what} {str(path)!r}: not a file name") from None
    if not stat.S_ISREG(mode):
        raise FileRuleError(f"{what} {path}: is {kind_of(mode)}, not a regular file")
    return path


def read_bounded(path: Path | str, limit: int, what: str) -> bytes:
    """A regular file's bytes, refused when it has more than ``limit``; never reads more than
    ``limit + 1`` bytes, whatever the file says its size is."""
    path = regular_input(path, what)
    try:
        # O_NONBLOCK: a file swapped for a FIFO after the check still cannot block the open
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise FileRuleError(f"{what} {path}: cannot read: {exc.strerror}") from None
    with os.fdopen(fd, "rb") as stream:
        mode = os.fstat(stream.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise FileRuleError(f"{what} {path}: is {kind_of(mode)}, not a regular file")
        try:
            data = stream.read(limit + 1)
        except OSError as exc:  # /proc/self/mem: a "regular" file that refuses reads
            raise FileRuleError(f"{what} {path}: cannot read: {exc.strerror}") from None
    if len(data) > limit:
        raise FileRuleError(f"{what} {path}: more than {limit} bytes; a {what} has at most"
                            f" {limit}")
    return data


def partial_of(path: Path) -> Path:
    return path.with_name(path.name + PARTIAL_SUFFIX)


def _identity(path: Path) -> tuple[int, int] | None:
    try:
        found = path.stat()
    except OSError:
        return None
    return found.st_dev, found.st_ino


def check_output(path: Path | str, option: str, *, inputs: Iterable[Path | str] = ()) -> Path:
    """An output ``path`` that this rule allows, before anything is read or written. Its
    partial file may be one of the inputs (`zccm mcap recover run.mcap.partial run.mcap`):
    ``written`` then writes through a second one."""
    shown, path = str(path), Path(path)  # as given: `./r` stays `./r` in what is said
    if path.name in ("", ".", "..") or "\x00" in str(path):
        raise FileRuleError(f"{option} {shown!r}: not a file name")
    if path.is_dir():
        raise FileRuleError(f"{option} {shown}: is a folder; give a file name")
    if not path.parent.is_dir():
        raise FileRuleError(f"{option} {shown}: the folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK):
        raise FileRuleError(f"{option} {shown}: the folder {path.parent} is not writable")
    sources = [Path(source) for source in inputs]
    mine = _identity(path)
    for source in sources:
        if (mine is not None and mine == _identity(source)) or source.resolve() == path.resolve():
            raise FileRuleError(f"{option} {shown}: is the input {source} itself; write"
                                " elsewhere")
    if path.is_symlink() or path.exists():  # a dangling link is its own kind: refused
        mode = path.stat().st_mode if path.exists() else path.lstat().st_mode
        if not stat.S_ISREG(mode):
            raise FileRuleError(f"{option} {shown}: exists and is {kind_of(mode)}; an output"
                                " is replaced only when it is a regular file")
    partial = partial_of(path)
    if partial.is_symlink() or (partial.exists() and not _among(partial, sources)):
        raise FileRuleError(f"{option} {shown}: {partial} exists (another writer's, or one"
                            " that was cut short: `zccm mcap recover` reads it); move it away")
    return path


def _among(path: Path, inputs: list[Path]) -> bool:
    mine = _identity(path)
    return mine is not None and any(mine == _identity(source) for source in inputs)


@contextmanager
def written(path: Path, *, inputs: Iterable[Path | str] = (),
            mode: int = 0o644) -> Iterator[IO[bytes]]:
    """A stream onto ``path``'s partial file, renamed onto ``path`` when the block ends
    without an error and removed when it does not."""
    partial = partial_of(path)
    if _among(partial, [Path(source) for source in inputs]):
        partial = partial.with_name(f"{path.name}.recovering{PARTIAL_SUFFIX}")
    stream = open_partial(path, partial=partial, mode=mode)
    try:
        yield stream
    except BaseException:
        stream.close()
        partial.unlink(missing_ok=True)
        raise
    finish_partial(stream, path, partial=partial)


def open_partial(path: Path, *, partial: Path | None = None, mode: int = 0o644) -> IO[bytes]:
    """``path``'s partial file, created here and now (it must not exist, not even as a link)
    with ``mode`` from the start: a private key is never readable by others, not for a moment."""
    partial = partial or partial_of(path)
    try:
        fd = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, mode)
    except FileExistsError:
        raise FileRuleError(f"{path}: {partial} exists (another writer's, or one that was cut"
                            " short); move it away") from None
    except OSError as exc:
        raise FileRuleError(f"{path}: cannot write {partial}: {exc.strerror}") from None
    return os.fdopen(fd, "wb")


def finish_partial(stream: IO[bytes], path: Path, *, partial: Path | None = None) -> None:
    """Close a partial file and put it in place of ``path``."""
    stream.flush()
    os.fsync(stream.fileno())
    stream.close()
    os.replace(partial or partial_of(path), path)


def write_file(path: Path, data: bytes, option: str, *, inputs: Iterable[Path | str] = (),
               mode: int = 0o644) -> None:
    """A whole small output, by the rule above."""
    with written(check_output(path, option, inputs=inputs), mode=mode) as stream:
        stream.write(data)
