"""Office and school supplies: tape rolls lying flat, a crayon box and a cardboard Office Depot box."""

from __future__ import annotations

from progport.tasks.assets.objects.parts import (
    BLACK,
    BLUE,
    CARDBOARD,
    GREEN,
    ORANGE,
    RED,
    RGB,
    WHITE,
    X_AXIS,
    YELLOW,
    Part,
    box,
    cone,
    cylinder,
    ellipsoid,
    ring,
)
from progport.tasks.assets.objects.spec import household_object


def tape_roll(outer: float, inner: float, height: float, color: RGB) -> tuple[Part, ...]:
    """A roll of tape on its cardboard core, lying on its side face."""
    return (
        ring(inner, outer, height, (0.0, 0.0, height / 2), color),
        ring(inner - 0.003, inner, height, (0.0, 0.0, height / 2), CARDBOARD),
    )


@household_object("silver tape", size=(0.1, 0.1, 0.048), mass=0.2)
def silver_tape() -> tuple[Part, ...]:
    return tape_roll(0.05, 0.036, 0.048, (190, 194, 200))


@household_object("yellow tape", size=(0.084, 0.084, 0.025), mass=0.08)
def yellow_tape() -> tuple[Part, ...]:
    return tape_roll(0.042, 0.03, 0.025, YELLOW)


@household_object("crayon box", size=(0.102, 0.06, 0.024), mass=0.1)
def crayon_box() -> tuple[Part, ...]:
    colors: tuple[RGB, ...] = (RED, BLUE, GREEN, ORANGE, (130, 60, 160), BLACK)
    tips = tuple(
        cone(0.0042, 0.012, (0.045, -0.022 + 0.0088 * i, 0.011), c, axis=X_AXIS) for i, c in enumerate(colors)
    )
    return (
        box((0.09, 0.06, 0.022), (0.0, 0.0, 0.011), YELLOW),
        box((0.028, 0.06, 0.001), (0.012, 0.0, 0.0225), (40, 140, 60)),
        ellipsoid((0.016, 0.01, 0.001), (-0.022, 0.0, 0.0225), (40, 140, 60)),
        *tips,
    )


@household_object("office depot box", size=(0.12, 0.09, 0.062), mass=0.15)
def office_depot_box() -> tuple[Part, ...]:
    return (
        box((0.12, 0.09, 0.06), (0.0, 0.0, 0.03), CARDBOARD),
        box((0.12, 0.03, 0.001), (0.0, 0.0, 0.0605), (214, 190, 140)),
        box((0.055, 0.022, 0.0012), (-0.025, 0.03, 0.0606), (220, 30, 40)),
        box((0.04, 0.004, 0.0014), (-0.025, 0.03, 0.0608), WHITE),
        cylinder(0.007, 0.0014, (0.035, -0.03, 0.0606), (90, 160, 60)),
    )
