"""Atomic file writes (temp file in the same folder + fsync + rename) and content checksums.

A crash or Ctrl-C during a write leaves either the old file or the new one, never a half-written one.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import stat
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import BinaryIO

from progport.errors import ConfigError


@contextmanager
def atomic_open(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """Open a temporary binary file beside ``path``; on success it replaces ``path`` atomically.

    As a plain ``open(path, "w")`` would: a symlink is written through (its target is replaced, the
    link stays) and an existing file keeps its mode (a 600 file stays 600) and, where this process may
    set them, its owner and group. The temporary's name is drawn before it is created, inside the
    block that removes it: an interrupt (a signal's KeyboardInterrupt) at any point leaves no
    temporary behind.
    """
    target = Path(os.path.realpath(path))  # through symlinks, to the file they name
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.parent / f".{target.name}.{secrets.token_hex(8)}.tmp"  # 64 random bits: never taken
    try:
        with open(tmp, "xb") as handle:  # mode 0666 less the umask, as for any new file
            _keep_mode(target, handle.fileno())
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except OSError as err:  # a full disk or a refused folder: named by the file meant, not the temporary
        with suppress(OSError):
            tmp.unlink(missing_ok=True)
        if err.filename is None or os.fsdecode(err.filename) == str(tmp):
            raise OSError(err.errno, err.strerror, str(target)) from err  # PermissionError stays one
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _keep_mode(target: Path, fd: int) -> None:
    """Give the open temporary ``fd`` the mode (and, where allowed, owner) of an existing ``target``."""
    try:
        info = os.stat(target)
    except FileNotFoundError:
        return  # a new file: the usual mode
    if (info.st_uid, info.st_gid) != (os.geteuid(), os.getegid()):
        with suppress(PermissionError):  # only root may give a file away
            os.fchown(fd, info.st_uid, info.st_gid)
    os.fchmod(fd, stat.S_IMODE(info.st_mode))  # after fchown, which may clear set-id bits


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path) as handle:
        handle.write(data)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def append_line(path: str | os.PathLike[str], data: bytes) -> None:
    """Append ``data`` (one whole line) to ``path`` in one write, then fsync: a crash tears at most it.

    A write the machine refuses (a full disk) takes back what it wrote, so no torn line is left to
    run into the next append, and raises an ``OSError`` that names ``path`` (``os.write`` names none).
    """
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        size = os.fstat(fd).st_size
        try:
            while data:
                data = data[os.write(fd, data) :]
            os.fsync(fd)
        except OSError as err:
            with suppress(OSError):
                os.ftruncate(fd, size)
            raise OSError(err.errno, err.strerror, os.fspath(path)) from err
    finally:
        os.close(fd)


def sha256_bytes(data: bytes) -> str:
    """Hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | os.PathLike[str], chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's contents, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def inside(root: str | os.PathLike[str], relative: str | os.PathLike[str]) -> Path:
    """Resolve ``relative`` under ``root`` and refuse paths that escape it (``..``, absolute, symlinks)."""
    base = Path(root).resolve()
    candidate = (base / relative).resolve()
    if candidate != base and base not in candidate.parents:
        raise ConfigError(f"path {str(relative)!r} leaves the output folder {str(base)!r}")
    return candidate
