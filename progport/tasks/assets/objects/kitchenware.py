"""Kitchenware: a frying pan, cups, a porcelain soup spoon and a salad plate (revolved profiles).

Colliders are convex hulls, so deep hollows are avoided where a suction cup would aim into them: the
porcelain cup holds coffee and the red plastic cup stands upside down, as stacked party cups do.
"""

from __future__ import annotations

from progport.tasks.assets.objects.parts import (
    BLACK,
    CHARCOAL,
    PORCELAIN,
    RED,
    WHITE,
    Y_AXIS,
    Part,
    box,
    cylinder,
    revolved,
    torus,
)
from progport.tasks.assets.objects.spec import household_object

SHADOW = (214, 212, 204)  # the inner floor of white porcelain, seen from above


def shell(bottom: float, top: float, height: float, wall: float) -> list[tuple[float, float]]:
    """Closed (radius, z) outline of an open vessel widening from ``bottom`` to ``top`` radius."""
    return [
        (0.0, 0.0),
        (bottom, 0.0),
        (top, height),
        (top - wall, height),
        (bottom - wall, wall),
        (0.0, wall),
    ]


@household_object("frypan", size=(0.151, 0.09, 0.028), mass=0.3)
def frypan() -> tuple[Part, ...]:
    return (
        revolved(shell(0.037, 0.045, 0.024, 0.0025), (-0.03, 0.0, 0.0), BLACK),
        cylinder(0.034, 0.001, (-0.03, 0.0, 0.003), CHARCOAL),
        box((0.062, 0.014, 0.008), (0.045, 0.0, 0.02), BLACK, pitch=-0.12),
        cylinder(0.004, 0.009, (0.068, 0.0, 0.024), CHARCOAL, sections=12),
    )


@household_object("porcelain cup", size=(0.1, 0.076, 0.075), mass=0.2)
def porcelain_cup() -> tuple[Part, ...]:
    return (
        revolved(shell(0.03, 0.038, 0.075, 0.003), (0.0, 0.0, 0.0), PORCELAIN),
        cylinder(0.0355, 0.004, (0.0, 0.0, 0.062), (96, 58, 32)),
        torus(0.017, 0.0045, (0.04, 0.0, 0.042), PORCELAIN, axis=Y_AXIS),
    )


@household_object("red cup", size=(0.093, 0.093, 0.09), mass=0.05)
def red_cup() -> tuple[Part, ...]:
    upside_down = [(0.0, 0.09), (0.032, 0.09), (0.0445, 0.0), (0.042, 0.0), (0.0295, 0.0875), (0.0, 0.0875)]
    return (
        revolved(upside_down, (0.0, 0.0, 0.0), RED),
        torus(0.0445, 0.002, (0.0, 0.0, 0.002), WHITE),
        *(torus(0.0445 - 0.0025 * k, 0.0012, (0.0, 0.0, 0.018 * k), (190, 30, 30)) for k in (1, 2)),
    )


@household_object("porcelain spoon", size=(0.128, 0.048, 0.025), mass=0.05)
def porcelain_spoon() -> tuple[Part, ...]:
    bowl = revolved(shell(0.012, 0.024, 0.02, 0.0025), (0.03, 0.0, 0.0), PORCELAIN)
    bowl.mesh.apply_scale((1.3, 1.0, 1.0))
    bowl.mesh.apply_translation((-0.009, 0.0, 0.0))
    return (
        bowl,
        cylinder(0.015, 0.001, (0.03, 0.0, 0.003), SHADOW),
        box((0.075, 0.014, 0.005), (-0.03, 0.0, 0.013), PORCELAIN, pitch=-0.27),
    )


@household_object("porcelain salad plate", size=(0.15, 0.15, 0.018), mass=0.3)
def porcelain_salad_plate() -> tuple[Part, ...]:
    profile = [(0.0, 0.0), (0.045, 0.0), (0.05, 0.004), (0.075, 0.016), (0.075, 0.018), (0.072, 0.018),
               (0.05, 0.007), (0.0, 0.007)]  # fmt: skip
    return (
        revolved(profile, (0.0, 0.0, 0.0), PORCELAIN, sections=48),
        torus(0.066, 0.0012, (0.0, 0.0, 0.0145), (90, 130, 200)),
    )
