"""Figurines: animal statues and toys on four legs, and a standing character figure (head along +x)."""

from __future__ import annotations

from dataclasses import dataclass

from progport.tasks.assets.objects.parts import (
    BLACK,
    BLUE,
    BROWN,
    GOLD,
    PINK,
    RED,
    RGB,
    SKIN,
    WHITE,
    X_AXIS,
    Y_AXIS,
    Part,
    box,
    cone,
    cylinder,
    ellipsoid,
    legs,
)
from progport.tasks.assets.objects.spec import household_object


@dataclass(frozen=True)
class Body:
    """Proportions of a four-legged figurine: body semi-axes, leg height and radius, head radius."""

    radii: tuple[float, float, float]
    leg: float
    leg_radius: float
    head: float
    color: RGB

    @property
    def z(self) -> float:
        return self.leg + self.radii[2] * 0.7

    @property
    def head_at(self) -> tuple[float, float, float]:
        return (self.radii[0] + self.head * 0.5, 0.0, self.z + self.radii[2] * 0.8)


def quadruped(body: Body, tail: float = 0.03) -> tuple[Part, ...]:
    """Body, four legs, head and a tail sloping down behind: the common frame of the animal figures."""
    rx, ry, _ = body.radii
    return (
        ellipsoid(body.radii, (0.0, 0.0, body.z), body.color),
        *legs((-0.6 * rx, 0.6 * rx), 0.55 * ry, body.leg + 0.01, body.leg_radius, body.color),
        ellipsoid((body.head * 1.2, body.head, body.head), body.head_at, body.color),
        cylinder(
            0.004, tail, (-rx - tail * 0.35, 0.0, body.z), body.color, axis=(-0.8, 0.0, -0.6), sections=8
        ),
    )


def _ears(body: Body, color: RGB) -> tuple[Part, ...]:
    hx, _, hz = body.head_at
    return tuple(
        box((0.008, 0.008, 0.012), (hx - 0.004, s * body.head * 0.6, hz + body.head), color) for s in (-1, 1)
    )


@household_object("dog statue", size=(0.134, 0.04, 0.087), mass=0.15)
def dog_statue() -> tuple[Part, ...]:
    bronze = (150, 112, 70)
    body = Body((0.035, 0.02, 0.02), leg=0.035, leg_radius=0.006, head=0.016, color=bronze)
    hx, _, hz = body.head_at
    snout = box((0.018, 0.014, 0.012), (hx + 0.022, 0.0, hz - 0.004), bronze)
    return (*quadruped(body), snout, *_ears(body, (110, 80, 50)))


@household_object("rhino figure", size=(0.152, 0.056, 0.082), mass=0.15)
def rhino_figure() -> tuple[Part, ...]:
    grey = (128, 128, 130)
    body = Body((0.05, 0.028, 0.026), leg=0.02, leg_radius=0.011, head=0.017, color=grey)
    hx, _, hz = body.head_at
    horn = cone(0.008, 0.02, (hx + 0.016, 0.0, hz + 0.006), (225, 215, 190), axis=(0.5, 0.0, 0.85))
    return (*quadruped(body, tail=0.02), horn, *_ears(body, grey))


@household_object("bull figure", size=(0.153, 0.062, 0.084), mass=0.15)
def bull_figure() -> tuple[Part, ...]:
    hide = (72, 48, 36)
    body = Body((0.045, 0.024, 0.024), leg=0.03, leg_radius=0.007, head=0.016, color=hide)
    hx, _, hz = body.head_at
    horns = tuple(
        cone(0.005, 0.02, (hx, s * 0.014, hz + 0.008), (235, 225, 200), axis=(0.2, s, 0.6)) for s in (-1, 1)
    )
    muzzle = box((0.012, 0.018, 0.012), (hx + 0.02, 0.0, hz - 0.006), (200, 160, 140))
    return (*quadruped(body, tail=0.035), *horns, muzzle)


@household_object("lion figure", size=(0.143, 0.056, 0.086), mass=0.15)
def lion_figure() -> tuple[Part, ...]:
    coat = (214, 164, 82)
    body = Body((0.042, 0.02, 0.02), leg=0.03, leg_radius=0.007, head=0.015, color=coat)
    hx, _, hz = body.head_at
    mane = ellipsoid((0.016, 0.028, 0.026), (hx - 0.01, 0.0, hz), (150, 84, 36))
    tuft = ellipsoid((0.007, 0.007, 0.007), (-0.068, 0.0, body.z - 0.022), (150, 84, 36))
    return (*quadruped(body, tail=0.04), mane, tuft)


@household_object("unicorn toy", size=(0.118, 0.036, 0.11), mass=0.12)
def unicorn_toy() -> tuple[Part, ...]:
    body = Body((0.035, 0.018, 0.018), leg=0.035, leg_radius=0.006, head=0.014, color=WHITE)
    hx, _, hz = body.head_at
    head = (hx, 0.0, hz + 0.012)
    return (
        ellipsoid(body.radii, (0.0, 0.0, body.z), WHITE),
        *legs((-0.021, 0.021), 0.01, body.leg + 0.01, body.leg_radius, WHITE),
        cylinder(0.009, 0.03, (hx - 0.012, 0.0, hz), WHITE, axis=(0.5, 0.0, 0.85)),
        ellipsoid((0.018, 0.012, 0.012), head, WHITE),
        cone(0.005, 0.028, (hx + 0.002, 0.0, hz + 0.022), GOLD, axis=(0.35, 0.0, 0.94)),
        ellipsoid((0.02, 0.007, 0.009), (hx - 0.02, 0.0, hz + 0.008), PINK),
        ellipsoid((0.016, 0.006, 0.008), (-0.042, 0.0, body.z - 0.004), PINK),
    )


@household_object("dinosaur figure", size=(0.157, 0.048, 0.09), mass=0.15)
def dinosaur_figure() -> tuple[Part, ...]:
    scales = (70, 140, 62)
    body = Body((0.038, 0.024, 0.024), leg=0.025, leg_radius=0.009, head=0.01, color=scales)
    return (
        ellipsoid(body.radii, (0.0, 0.0, body.z), scales),
        *legs((-0.022, 0.022), 0.014, body.leg + 0.012, body.leg_radius, scales),
        cylinder(0.008, 0.05, (0.045, 0.0, body.z + 0.022), scales, axis=(0.6, 0.0, 0.8)),
        ellipsoid((0.014, 0.009, 0.008), (0.062, 0.0, 0.082), scales),
        cone(0.012, 0.055, (-0.028, 0.0, body.z), scales, axis=(-0.97, 0.0, -0.25)),
        *(cone(0.005, 0.009, (x, 0.0, body.z + 0.021), (40, 100, 40)) for x in (-0.02, -0.005, 0.01)),
    )


@household_object("mario figure", size=(0.06, 0.078, 0.103), mass=0.12)
def mario_figure() -> tuple[Part, ...]:
    return (
        cylinder(0.03, 0.008, (0.0, 0.0, 0.004), BLACK),
        *(box((0.022, 0.012, 0.01), (0.004, s * 0.009, 0.013), BROWN) for s in (-1, 1)),
        *(cylinder(0.0055, 0.02, (0.0, s * 0.009, 0.026), BLUE, sections=16) for s in (-1, 1)),
        ellipsoid((0.014, 0.017, 0.016), (0.0, 0.0, 0.047), BLUE),
        ellipsoid((0.012, 0.015, 0.008), (0.0, 0.0, 0.06), RED),
        *(cylinder(0.005, 0.02, (0.0, s * 0.022, 0.055), RED, axis=Y_AXIS, sections=16) for s in (-1, 1)),
        *(ellipsoid((0.006, 0.006, 0.006), (0.0, s * 0.033, 0.055), WHITE) for s in (-1, 1)),
        ellipsoid((0.015, 0.015, 0.015), (0.0, 0.0, 0.08), SKIN),
        ellipsoid((0.005, 0.005, 0.005), (0.016, 0.0, 0.078), SKIN),
        box((0.004, 0.014, 0.004), (0.015, 0.0, 0.073), BLACK),
        ellipsoid((0.016, 0.016, 0.01), (-0.001, 0.0, 0.092), RED),
        cylinder(0.009, 0.003, (0.014, 0.0, 0.089), RED, axis=(0.2, 0.0, 1.0)),
        cylinder(0.003, 0.002, (0.0, 0.0, 0.1), WHITE, axis=X_AXIS),
    )
