"""Reading a colour image as 8-bit RGB, rescaled by the image's own bit depth (or refused, never clipped).

``convert("RGB")`` alone clips: a 16-bit greyscale PNG (mode ``I;16``) comes out all white and a
float TIFF (mode ``F``) nearly black. Here every mode is either mapped onto 0..255 by what its
values mean or refused with a message naming the file and the mode:

- 8-bit modes (``1``, ``L``, ``P``, ``RGB``, ``CMYK``, ``YCbCr``) convert as Pillow converts them;
  ``LA``, ``PA``, ``RGBA`` (and a palette's transparency) lose their alpha channel.
- 16-bit greyscale (``I;16``, ``I;16B``, ...) is divided by 257 (65535 -> 255) and rounded.
- float greyscale (``F``) must be finite and lie in [0, 1] (scaled by 255) or, when its maximum is
  over 1, in [0, 255] (rounded); anything else is refused, saying the range found.
- 32-bit integer greyscale (``I``) is refused: its bit depth is not known.

An image with several frames (an animation), or whose EXIF orientation turns or mirrors it when
displayed, is refused too: which picture, which way up, would be a guess.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from progport.errors import DataError

_EIGHT_BIT = frozenset({"1", "L", "P", "RGB", "RGBA", "LA", "PA", "La", "RGBa", "RGBX", "CMYK", "YCbCr"})
_SIXTEEN_BIT = frozenset({"I;16", "I;16L", "I;16B", "I;16N"})
_ORIENTATION = 0x0112  # the EXIF tag; 1: stored as shown


def read_rgb(path: Path, shape: tuple[int, int], flag: str = "--rgb") -> Any:
    """The image at ``path`` as an (H, W, 3) uint8 array; its size is checked against ``shape``
    (rows, columns) from the header, before any pixel is decoded. Damage, a wrong size or a mode
    that cannot be mapped onto 8-bit colours is a ``DataError`` naming ``flag`` and the file."""
    return _read(path, shape, f"{flag} {path}")


def read_rgb_bytes(data: bytes, shape: tuple[int, int], where: str) -> Any:
    """``read_rgb`` of an image file's bytes (sent over HTTP to ``progport serve``); errors start with ``where``."""
    import io

    return _read(io.BytesIO(data), shape, where)


def _read(source: Any, shape: tuple[int, int], where: str) -> Any:
    """The image in ``source`` (a path or a binary file) as (H, W, 3) uint8; see ``read_rgb``."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(source) as image:
            width, height = image.size
            if (height, width) != shape:
                raise DataError(
                    f"{where}: image is {width}x{height} pixels; a heightmap image is "
                    f"{shape[1]}x{shape[0]} (width x height)"
                )
            frames = getattr(image, "n_frames", 1)
            if frames != 1:
                raise DataError(f"{where}: the image has {frames} frames; give one still image")
            turned = image.getexif().get(_ORIENTATION, 1)
            if turned != 1:
                raise DataError(
                    f"{where}: EXIF orientation {turned} turns or mirrors the image when shown; "
                    "save the pixels the right way up without it"
                )
            return _as_rgb8(image, where)
    except (OSError, UnidentifiedImageError, Image.DecompressionBombError, ValueError) as err:
        raise DataError(f"{where}: cannot read the RGB image ({err})") from None


def _as_rgb8(image: Any, where: str) -> Any:
    """The decoded ``image`` as (H, W, 3) uint8 (see the module docstring for each mode)."""
    import numpy as np

    mode = image.mode
    if mode in _EIGHT_BIT:
        return np.asarray(image.convert("RGB"), dtype=np.uint8)
    if mode in _SIXTEEN_BIT:
        grey = np.asarray(image).astype(np.float64) / 257.0
    elif mode == "F":
        grey = _float_grey(np.asarray(image, dtype=np.float64), where)
    elif mode == "I":
        raise DataError(
            f"{where}: 32-bit integer image (mode I) of unknown bit depth; save it as 8-bit or 16-bit"
        )
    else:
        raise DataError(f"{where}: image mode {mode} is not supported; save it as 8-bit RGB")
    grey8 = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
    return np.repeat(grey8[:, :, None], 3, axis=2)


def _float_grey(values: Any, where: str) -> Any:
    """Float greyscale on 0..255: [0, 1] is scaled by 255, [0, 255] kept; other ranges refused."""
    import numpy as np

    if not np.isfinite(values).all():
        bad = int((~np.isfinite(values)).sum())
        raise DataError(f"{where}: float image (mode F) has {bad} NaN or infinite pixels")
    low, high = (float(values.min()), float(values.max())) if values.size else (0.0, 0.0)
    if low < 0 or high > 255:
        raise DataError(
            f"{where}: float image (mode F) has values in [{low:g}, {high:g}]; "
            "it must lie in [0, 1] or [0, 255]"
        )
    return values * 255.0 if high <= 1 else values
