"""One run at a time per output folder: an exclusive ``flock`` on a lock file inside it.

A second run on a folder fails at once (a ``ConfigError`` naming the folder and the command holding
it) instead of both writing the same files. The lock goes with the process, even on kill -9, so a
crashed run never leaves a folder locked; the lock file itself stays (it holds the holder's name),
except where a run that failed made the folder and left nothing else in it: then neither stays.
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
    which command holds the folder. A block that fails (a check after the lock, an interrupt) in a
    folder this lock made, and that holds nothing but the lock file, leaves no folder behind.
    """
    key = folder.resolve()
    if key in _held:
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    made = _missing(folder)
    try:
        fd = _open_locked(folder, command, name)
    except BaseException:
        _remove_if_bare(made, name)  # an unlockable (or taken) folder that was not there stays not there
        raise
    try:
        with suppress(OSError):  # who holds it, for a refused run's message (the lock is what counts)
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"progport {command}\npid {os.getpid()}\n".encode(), 0)
        _held[key] = 1
        try:
            yield
        except BaseException:
            _remove_if_bare(made, name)  # still locked: a run waiting on it is refused, not misled
            raise
        finally:
            del _held[key]
            with suppress(OSError):
                os.ftruncate(fd, 0)  # no holder named once released
    finally:
        os.close(fd)  # releases the lock (spawned worker processes never hold it)


def _open_locked(folder: Path, command: str, name: str) -> int:
    """Open ``folder/name`` and take its ``flock``; again if the run before removed it meanwhile."""
    for _ in range(_TRIES):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(folder / name, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as err:
            raise DataError(f"{folder}: cannot create its lock file {name} ({err.strerror or err})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            holder = _holder(fd, command)
            os.close(fd)
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise ConfigError(
                    f"{folder} is in use by another `progport {holder}` run (it holds {name}); "
                    "wait for it to finish or use another --out"
                ) from None
            raise DataError(f"{folder}: cannot lock {name} ({err.strerror or err})") from None
        if _same_file(fd, folder / name):
            return fd
        os.close(fd)  # locked a file a failed run had just removed (with its bare folder): open it anew
    raise ConfigError(f"{folder} is in use by another `progport` run (its lock file {name} keeps changing)")


_TRIES = 10  # lock files replaced under us in a row before giving up (each needs a run failing at once)


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd`` (a failed run may have removed it)."""
    try:
        here, there = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)


def _missing(folder: Path) -> list[Path]:
    """``folder`` and those of its parents that do not exist yet, deepest first (what a lock makes)."""
    missing: list[Path] = []
    path = folder.absolute()
    while not os.path.lexists(path) and path != path.parent:
        missing.append(path)
        path = path.parent
    return missing


def _remove_if_bare(made: list[Path], name: str) -> None:
    """Remove the folders of ``made`` (deepest first) while they hold nothing but the lock file ``name``."""
    if not made:
        return
    with suppress(OSError):
        if {entry.name for entry in made[0].iterdir()} <= {name}:
            (made[0] / name).unlink(missing_ok=True)
        for path in made:
            path.rmdir()  # OSError once one holds something: the rest stay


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
