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
