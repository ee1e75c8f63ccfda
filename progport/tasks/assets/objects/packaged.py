"""Packaged goods: a Butterfinger chocolate bar and a Pepsi Max carton, lying flat."""

from __future__ import annotations

from shapely.geometry import Point

from progport.tasks.assets.objects.parts import WHITE, Part, box, extrusion
from progport.tasks.assets.objects.spec import household_object

PEPSI_RED = (220, 30, 50)
PEPSI_BLUE = (20, 70, 170)


@household_object("butterfinger chocolate", size=(0.13, 0.042, 0.016), mass=0.06)
def butterfinger_chocolate() -> tuple[Part, ...]:
    wrapper = (250, 196, 30)
    return (
        box((0.118, 0.04, 0.015), (0.0, 0.0, 0.0075), wrapper),
        *(box((0.006, 0.042, 0.004), (s * 0.062, 0.0, 0.0075), (250, 220, 110)) for s in (-1, 1)),
        box((0.07, 0.02, 0.001), (0.0, 0.0, 0.0155), (30, 60, 160)),
        box((0.05, 0.006, 0.0012), (0.0, 0.0, 0.0158), (230, 40, 40)),
    )


def pepsi_globe(x: float, radius: float, z: float) -> tuple[Part, ...]:
    """The red-white-blue globe logo, centred at (``x``, 0) as flat disc segments on a surface at height ``z``."""
    disc = Point(x, 0.0).buffer(radius, 32)
    red = disc.intersection(Point(x - 0.3 * radius, 0.95 * radius).buffer(0.9 * radius, 32))
    blue = disc.difference(Point(x + 0.3 * radius, 0.75 * radius).buffer(1.05 * radius, 32))
    return (
        extrusion(disc, 0.001, z, WHITE),
        extrusion(red, 0.0012, z, PEPSI_RED),
        extrusion(blue, 0.0012, z, PEPSI_BLUE),
    )


@household_object("pepsi max box", size=(0.121, 0.071, 0.061), mass=0.2)
def pepsi_max_box() -> tuple[Part, ...]:
    return (
        box((0.12, 0.07, 0.06), (0.0, 0.0, 0.03), (22, 22, 28)),
        box((0.121, 0.071, 0.008), (0.0, 0.0, 0.012), PEPSI_BLUE),
        box((0.05, 0.012, 0.001), (0.025, 0.0, 0.0605), PEPSI_BLUE),
        *pepsi_globe(-0.03, 0.02, 0.06),
    )
