"""One run at a time per output folder: an exclusive ``flock`` on a lock file inside it.

A second run on a folder fails at once (a ``ConfigError`` naming the folder and the command holding
it) instead of both writing the same files. The lock goes with the process, even on kill -9, so a
crashed run never leaves a folder locked; the lock file itself stays (it holds the holder's name).
Re-entrant within a process: a caller may hold it around a function that takes it again.
"""

from __future__ import annotations

import errno
import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from progport.errors import ConfigError, DataError

LOCK_FILE = ".progport.lock"

_held: dict[Path, int] = {}  # folders this process has locked, and how deep


def _holder(fd: int, fallback: str) -> str:
    """The command the lock file says holds it (its first line: ``progport train``), else ``fallback``."""
    try:
        first = os.pread(fd, 200, 0).decode("utf-8", "replace").split("\n", 1)[0]
    except OSError:
        first = ""
    word = first.removeprefix("progport ")
    named = first.startswith("progport ") and word.replace(" ", "").replace("-", "").isalpha()
    return word if named else fallback


@contextmanager
def folder_lock(folder: Path, command: str, name: str = LOCK_FILE) -> Iterator[None]:
    """Create ``folder`` if needed and hold its lock ``name`` for the block (ConfigError at once if taken).

    ``command`` (``train``, ``demos``, ...) is written into the lock file, so a refused run can say
    which command holds the folder.
    """
    key = folder.resolve()
    if key in _held:
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / name, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise DataError(f"{folder}: cannot create its lock file {name} ({err.strerror or err})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise ConfigError(
                    f"{folder} is in use by another `progport {_holder(fd, command)}` run (it holds {name}); "
                    "wait for it to finish or use another --out"
                ) from None
            raise DataError(f"{folder}: cannot lock {name} ({err.strerror or err})") from None
        with suppress(OSError):  # who holds it, for a refused run's message (the lock is what counts)
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"progport {command}\npid {os.getpid()}\n".encode(), 0)
        _held[key] = 1
        try:
            yield
        finally:
            del _held[key]
            with suppress(OSError):
                os.ftruncate(fd, 0)  # no holder named once released
    finally:
        os.close(fd)  # releases the lock (spawned worker processes never hold it)


@contextmanager
def file_lock(path: str | os.PathLike[str]) -> Iterator[None]:
    """Hold an exclusive ``flock`` on the sidecar ``.NAME.lock`` beside ``path`` for the block, waiting
    for it: a read-merge-write of ``path`` by several processes then runs one at a time.

    Beside the file a symlink names, so every link to one file shares its lock. Waiting is
    interruptible (SIGINT and SIGTERM end it as they end any command).
    """
    target = Path(os.path.realpath(path))
    lock = target.parent / f".{target.name}.lock"
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise DataError(f"{target}: cannot create its lock file {lock.name} ({err.strerror or err})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError as err:
            raise DataError(f"{target}: cannot lock {lock.name} ({err.strerror or err})") from None
        yield
    finally:
        os.close(fd)
