"""Letters and digits as planar outlines: a glyph of a font matplotlib ships, turned into a shapely polygon.

The glyph's closed contours are combined by the even-odd rule (the hole of an A or an 8 stays open),
then centred on their area centroid and scaled to the kit shapes' circumradius, so a "letter Q" is
extruded and rendered exactly as the benchmark's kit letters are, though no task has one.
"""

from __future__ import annotations

import os
from functools import reduce
from typing import Final

import numpy as np
from shapely import affinity
from shapely.geometry import Polygon

from progport.tasks.assets import polygon_mesh
from progport.tasks.assets.shapes import SHAPE_RADIUS

FONTS: Final = ("DejaVuSans-Bold.ttf", "DejaVuSerif-Bold.ttf")  # both ship with matplotlib


def glyph_outline(char: str, font: str = FONTS[0]) -> Polygon:
    """The outline of ``char`` in ``font`` (a file of matplotlib's font folder), centroid at the origin,
    circumradius ``SHAPE_RADIUS``; upright for a reader looking down with +y to the right, -x up
    (the kit letters' convention)."""
    import matplotlib
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath

    path = TextPath((0.0, 0.0), char, size=10.0, prop=FontProperties(fname=_font_file(font, matplotlib)))
    contours = [Polygon(points) for points in path.to_polygons() if np.shape(points)[0] >= 3]
    shape = reduce(lambda a, b: a.symmetric_difference(b), (c.buffer(0) for c in contours))
    glyph = polygon_mesh.as_polygon(shape, f"glyph {char!r}")
    glyph = affinity.rotate(glyph, 90.0, origin=(0.0, 0.0))  # glyph-up (+y) -> -x, glyph-right -> +y
    centre = glyph.centroid
    centred = affinity.translate(glyph, -centre.x, -centre.y)
    points = np.asarray(centred.exterior.coords)
    scale = SHAPE_RADIUS / float(np.max(np.hypot(points[:, 0], points[:, 1])))
    return polygon_mesh.as_polygon(affinity.scale(centred, scale, scale, origin=(0.0, 0.0)), f"glyph {char!r}")


def _font_file(font: str, matplotlib: object) -> str:
    """The path of a font file shipped with matplotlib."""
    return os.path.join(matplotlib.get_data_path(), "fonts", "ttf", font)  # type: ignore[attr-defined]
