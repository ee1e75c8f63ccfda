"""The decoding-time footprint fit: overhang areas, turned footprints, the margin cascade, the logits."""

from __future__ import annotations

import math

import numpy as np
import torch

from progport.backends.action.cliport import CliportOptions
from progport.backends.action.footprint import (
    CORNER_REACH,
    ROUND_FILL,
    SQUARE_FILL,
    corner_margin,
    rectangle_fill,
)
from progport.backends.action.transporter.backend import TransporterOptions
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.fit import fit_logits, fitting_places, outside_area

CONFIG = TransporterConfig(height=40, width=40, n_rotations=4, crop_size=16, widths=(8,), embed_dim=4)


def _rectangle(top: int, left: int, rows: int, cols: int, size: int = 40) -> torch.Tensor:
    grid = torch.zeros(1, 1, size, size)
    grid[0, 0, top : top + rows, left : left + cols] = 1.0
    return grid


def _disc(centre: tuple[int, int], radius: float, size: int = 40) -> torch.Tensor:
    rows, cols = torch.meshgrid(torch.arange(size), torch.arange(size), indexing="ij")
    return (torch.hypot(rows - centre[0] + 0.0, cols - centre[1] + 0.0) <= radius).float()[None, None]


def test_outside_area_counts_the_footprint_beyond_the_place_map_per_rotation() -> None:
    # A 2 x 6 bar picked at its middle; the place map is a slot 6 rows tall and 2 columns wide.
    bar = _rectangle(5, 5, 2, 6)
    slot = _rectangle(20, 20, 6, 2)
    outside = outside_area(bar, slot, torch.tensor([[6, 8]]), CONFIG)[0]
    # unturned or turned a half, 4 of the bar's 6 columns stick out of the slot at best (8 pixels)
    assert [round(float(outside[r].min()), 4) for r in (0, 2)] == [8.0, 8.0]
    # turned a quarter either way it fits at exactly one place, its pick pixel 1 row off the middle
    fits = [torch.nonzero(outside[r] <= 1e-4).tolist() for r in (1, 3)]
    assert fits == [[[23, 20]], [[22, 21]]]
    assert round(float(outside[1, 5, 5]), 4) == 12.0  # far from the slot: all of it outside
    # off the image counts as outside, not inside
    everywhere = torch.ones(1, 1, 40, 40)
    assert float(outside_area(bar, everywhere, torch.tensor([[6, 8]]), CONFIG)[0, 0, 0, 0]) > 5.0


def test_a_round_footprint_keeps_a_margin_from_the_rim_where_the_box_leaves_room() -> None:
    """Geometry at a slack of 1.5 px (the disc's one-pixel tip may lie over the rim)."""
    hat = _disc((8, 8), 4.0)
    pick = torch.tensor([[8, 8]])
    margin = torch.tensor([CORNER_REACH])
    roomy, tight = _rectangle(10, 10, 24, 24), _rectangle(10, 10, 9, 9)
    fits_roomy = fitting_places(hat, roomy, pick, margin, CONFIG, slack=1.5)[0, 0]
    rows, cols = torch.nonzero(fits_roomy, as_tuple=True)
    # radius 4 plus the 0.41 x radius margin (2 px): centres at least 6 px in from the rim
    assert int(rows.min()) >= 10 + 6 and int(rows.max()) <= 33 - 6
    assert int(cols.min()) >= 10 + 6 and int(cols.max()) <= 33 - 6
    # without a margin the disc may touch the rim, and its one-pixel tip (within the slack) lie over it
    bare = torch.nonzero(fitting_places(hat, roomy, pick, torch.zeros(1), CONFIG, slack=1.5)[0, 0], as_tuple=True)
    assert int(bare[0].min()) == 10 + 4 - 1
    # at the default slack (0.5 px, chosen on val) the tip may not lie over the rim
    strict = torch.nonzero(fitting_places(hat, roomy, pick, torch.zeros(1), CONFIG)[0, 0], as_tuple=True)
    assert int(strict[0].min()) == 10 + 4
    # in a box no larger than the disc's square no margin fits: the bare footprint is asked for
    fits_tight = fitting_places(hat, tight, pick, margin, CONFIG, slack=1.5)[0, 0]
    # (the centre, or a pixel off it with the disc's one-pixel tip over the rim, within the slack)
    assert torch.nonzero(fits_tight).tolist() == [[13, 14], [14, 13], [14, 14], [14, 15], [15, 14]]
    # where nothing fits at all, nothing is marked
    assert not fitting_places(hat, _rectangle(10, 10, 5, 5), pick, margin, CONFIG, slack=1.5).any()


def test_fit_logits_moves_the_maximum_into_a_fitting_place_only_where_asked_and_possible() -> None:
    block = _rectangle(4, 4, 4, 4)
    box = _rectangle(20, 20, 10, 10)
    pick = torch.tensor([[5, 5]])
    logits = torch.zeros(1, CONFIG.n_rotations, 40, 40)
    logits[0, 0, 20, 20] = 5.0  # the model's favourite: one row and column over the top-left rim
    logits[0, 2, 26, 26] = 1.0  # the best place that fits
    fitted = fit_logits(logits, block, box, pick, torch.zeros(1), CONFIG)
    best = int(fitted.flatten().argmax())
    assert (best // 1600, best % 1600 // 40, best % 40) == (2, 26, 26)
    no_fit = torch.tensor([math.nan])
    assert torch.equal(fit_logits(logits, block, box, pick, no_fit, CONFIG), logits)
    too_small = _rectangle(20, 20, 2, 2)
    assert torch.equal(fit_logits(logits, block, too_small, pick, torch.zeros(1), CONFIG), logits)


def test_corner_margins_are_for_round_footprints_and_not_for_boxes_at_any_turn() -> None:
    rows, cols = np.mgrid[0:200, 0:200].astype(np.float64)
    for radius in (8.0, 13.0, 20.0):  # full-resolution discs of 2.5 to 6 cm
        disc = np.hypot(rows - 100, cols - 100) <= radius
        assert rectangle_fill(disc) < ROUND_FILL and corner_margin(disc) == CORNER_REACH
    for length, width, turn in ((12, 26, 0), (12, 26, 30), (16, 16, 45), (8, 24, 15), (20, 28, 60)):
        a = math.radians(turn)
        u = (cols - 100) * math.cos(a) + (rows - 100) * math.sin(a)
        v = -(cols - 100) * math.sin(a) + (rows - 100) * math.cos(a)
        box = (np.abs(u) <= width / 2) & (np.abs(v) <= length / 2)
        assert rectangle_fill(box) > SQUARE_FILL and corner_margin(box) == 0.0
    two = np.zeros((200, 200), dtype=bool)
    two[10:30, 10:40] = two[100:130, 60:80] = True  # two boxes: each is measured, then averaged
    assert corner_margin(two) == 0.0 and corner_margin(np.zeros((20, 20))) == 0.0


def test_the_fit_is_on_for_packing_and_off_for_the_cliport_baseline() -> None:
    assert TransporterOptions().fit_actions == ("pack",)
    assert CliportOptions().fit_actions == ()
