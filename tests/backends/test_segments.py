"""RGB-D segments of an observation, and soft masks snapped to them (what the learned grounding does
with its coarse masks)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from progport.backends.grounding.segments import SegmentSettings, rgbd_segments, snap
from progport.core import workspace as ws
from progport.core.records import Observation


def boxed_blocks() -> Observation:
    """A brown box (5 mm floor, rim 5.5 cm) holding two cyan blocks 3 px apart, a gray block on the table."""
    rgb = np.full((ws.HEIGHT, ws.WIDTH, 3), 40, np.uint8)
    height = np.zeros((ws.HEIGHT, ws.WIDTH), np.float32)
    rgb[100:160, 40:100] = (150, 100, 70)
    height[100:160, 40:100] = 0.055  # rim
    height[102:158, 42:98] = 0.005  # floor
    for rows in (np.s_[105:125], np.s_[128:150]):  # two blocks, a 3-pixel gap between them
        rgb[rows, 50:90] = (110, 200, 200)
        height[rows, 50:90] = 0.055
    rgb[20:40, 20:40] = (128, 128, 128)
    height[20:40, 20:40] = 0.05
    return Observation(rgb, height, "pack all the cyan blocks into the brown box")


def test_segments_follow_height_and_colour_edges() -> None:
    labels = rgbd_segments(boxed_blocks())
    upper, lower, floor, table = labels[115, 70], labels[140, 70], labels[126, 70], labels[5, 5]
    assert len({upper, lower, floor, table}) == 4  # blocks of one colour stay apart across the gap
    assert (labels[105:125, 50:90] == upper).all() and (labels[20:40, 20:40] != table).all()
    assert labels[101, 70] == labels[100, 40]  # the rim is one ring, apart from the floor
    assert labels[101, 70] != floor


def test_snap_averages_a_blurred_mask_over_each_segment() -> None:
    obs = boxed_blocks()
    cyan = np.zeros(obs.height.shape, np.float32)
    cyan[105:150, 50:90] = 1.0
    blurred = ndimage.gaussian_filter(cyan, 3.0)  # what a coarse network's output looks like
    assert blurred[126, 70] > 0.5  # the gap between the blocks is inside the blurred mask
    snapped = snap(blurred[None], rgbd_segments(obs))[0]
    assert snapped[126, 70] < 0.3 and snapped[115, 70] > 0.8 and snapped[140, 70] > 0.8
    assert np.ptp(snapped[105:125, 50:90]) < 1e-6  # one value per segment
    _, instances = ndimage.label(snapped > 0.5)
    assert instances == 2  # two blocks again, not one blob
    table = np.zeros_like(blurred)
    table[60:64, 120:124] = 0.9  # on the table, the largest segment: kept as it was
    assert np.array_equal(snap(table[None], rgbd_segments(obs))[0], table)
    everything = SegmentSettings(largest=1.0)
    assert snap(table[None], rgbd_segments(obs), everything)[0].max() < 0.01


def test_snap_keeps_a_blurred_mask_off_the_table_around_an_object() -> None:
    obs = boxed_blocks()
    gray = np.zeros(obs.height.shape, np.float32)
    gray[20:40, 20:40] = 1.0
    blurred = ndimage.gaussian_filter(gray, 2.0)
    assert blurred[19, 30] > 0.4 and blurred[17, 30] > 0.1  # the blur spills onto the table around it
    labels = rgbd_segments(obs)
    snapped = snap(blurred[None], labels)[0]
    assert (snapped[20:40, 20:40] > 0.8).all() and snapped[18:20, 20:40].max() == 0.0  # its 2-pixel halo
    assert snapped[17, 30] == blurred[17, 30]  # farther out the table keeps the raw values
    assert np.array_equal(snapped > 0.4, gray > 0.5)  # the block's own edges, not a pixel more
    kept = snap(blurred[None], labels, SegmentSettings(halo=0))[0]
    assert kept[19, 30] == blurred[19, 30] and (kept > 0.4).sum() > (gray > 0.5).sum()
