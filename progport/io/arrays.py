"""Reading one ``.npy`` array a user gave, its header checked before its data is read."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from progport.errors import DataError


def map_npy(path: Path, where: str, kinds: str, must: str) -> np.ndarray:
    """A read-only memory map of the array in ``path`` whose dtype kind is one of ``kinds`` (e.g. "fiu").

    Only the header is read, so a huge or wrong file is refused (one DataError starting with ``where``,
    ``must`` saying what the values must be) before its data is loaded; pickled objects never load.
    """
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise DataError(f"{where}: cannot read the array ({err})") from None
    if not isinstance(array, np.ndarray):
        raise DataError(f"{where}: expected one .npy array, found an .npz archive")
    if array.dtype.kind not in kinds or array.dtype.fields is not None:
        raise DataError(f"{where}: {must}, not dtype {array.dtype}")
    return array


def read_npy_bytes(data: bytes, where: str, kinds: str, must: str) -> np.ndarray:
    """The array in ``data`` (a ``.npy`` file's bytes, sent over HTTP to ``progport serve``), its header
    read and its dtype kind checked (one of ``kinds``) before the data; pickled objects never load.
    Errors are one DataError starting with ``where``; ``must`` says what the values must be."""
    import io

    stream = io.BytesIO(data)
    try:
        version = np.lib.format.read_magic(stream)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
        else:
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
    except (OSError, ValueError, EOFError) as err:
        raise DataError(f"{where}: not a .npy array ({err})") from None
    if dtype.kind not in kinds or dtype.fields is not None:
        raise DataError(f"{where}: {must}, not dtype {dtype}")
    expected = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if len(data) - stream.tell() != expected:
        raise DataError(
            f"{where}: the header says shape {shape} of {dtype} ({expected} bytes), "
            f"but {len(data) - stream.tell()} bytes follow it"
        )
    array = np.frombuffer(data, dtype=dtype, offset=stream.tell())
    if fortran:
        return np.asfortranarray(array.reshape(shape[::-1]).T)
    return array.reshape(shape)
