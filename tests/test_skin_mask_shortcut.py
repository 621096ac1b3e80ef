"""``skin.cleaned_mask`` skips labelling the raw skin regions where too few two-pixel-wide
pixels were removed by the opening for any region to be restored; the masks are the same as
with the regions always labelled (the reference below, the function as it was), on random
masks of noise, blobs and edge-on (two-pixel-wide) strips."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from voodoo_cli.frontends.config import SkinConfig
from voodoo_cli.frontends.skin import cleaned_mask


def _reference(raw: np.ndarray, config: SkinConfig) -> np.ndarray:
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (config.open_px, config.open_px))
    opened = cv2.morphologyEx(raw, cv2.MORPH_OPEN, kernel)
    mask = cv2.morphologyEx(opened, cv2.MORPH_CLOSE, kernel).astype(bool)
    if np.count_nonzero(raw > opened) < config.min_blob_area_px:
        return mask
    count, regions, stats, _ = cv2.connectedComponentsWithStats(raw, connectivity=8)
    survived = np.bincount(regions[opened.astype(bool)], minlength=count) > 0
    two_wide = cv2.morphologyEx(raw, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)).astype(bool)
    thick_enough = np.bincount(regions[two_wide], minlength=count) >= config.min_blob_area_px // 2
    restore = (stats[:, cv2.CC_STAT_AREA] >= config.min_blob_area_px) & ~survived & thick_enough
    restore[0] = False
    return mask | restore[regions] if restore.any() else mask


def _raw(rng: np.random.Generator, density: float, strips: int, blobs: int) -> np.ndarray:
    raw = (rng.random((120, 160)) < density).astype(np.uint8)
    for _ in range(blobs):
        cv2.circle(raw, (int(rng.integers(0, 160)), int(rng.integers(0, 120))),
                   int(rng.integers(2, 12)), 1, -1)
    for _ in range(strips):  # an edge-on hand: two (or one, or three) pixels wide
        r, c = int(rng.integers(0, 110)), int(rng.integers(0, 140))
        length, width = int(rng.integers(4, 20)), int(rng.integers(1, 4))
        if rng.random() < 0.5:
            raw[r:r + length, c:c + width] = 1
        else:
            raw[r:r + width, c:c + length] = 1
    return raw


@pytest.mark.parametrize("open_px, min_area", [(3, 20), (5, 20), (3, 7), (3, 1)])
def test_cleaned_masks_equal_the_reference(open_px, min_area):
    config = SkinConfig(open_px=open_px, min_blob_area_px=min_area)
    rng = np.random.default_rng(open_px * 100 + min_area)
    restored = skipped = 0
    for trial in range(120):
        raw = _raw(rng, density=rng.choice([0.0, 0.002, 0.01, 0.05]),
                   strips=int(rng.integers(0, 4)), blobs=int(rng.integers(0, 4)))
        mine, theirs = cleaned_mask(raw, config), _reference(raw, config)
        np.testing.assert_array_equal(mine, theirs)
        opened = cv2.morphologyEx(raw, cv2.MORPH_OPEN, cv2.getStructuringElement(
            cv2.MORPH_ELLIPSE, (open_px, open_px)))
        closed = cv2.morphologyEx(opened, cv2.MORPH_CLOSE, cv2.getStructuringElement(
            cv2.MORPH_ELLIPSE, (open_px, open_px))).astype(bool)
        restored += bool((theirs & ~closed).any())
        two_wide = cv2.morphologyEx(raw, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)).astype(bool)
        removed = raw > opened
        skipped += (np.count_nonzero(removed) >= min_area
                    and np.count_nonzero(two_wide & removed) < min_area // 2)
    assert restored > 0  # both ways were taken: regions restored, and labelling skipped
    if min_area > 1:
        assert skipped > 0


def test_an_edge_on_hand_comes_back():
    config = SkinConfig(open_px=3, min_blob_area_px=20)
    raw = np.zeros((60, 80), np.uint8)
    raw[10:30, 20:22] = 1  # two pixels wide, 40 pixels: the opening removes it all
    raw[40, 5:60] = 1  # a one-pixel line: not restored
    mask = cleaned_mask(raw, config)
    assert mask[10:30, 20:22].all() and not mask[40].any()
