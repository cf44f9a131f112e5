"""``clutter_disc_columns`` (Stage III, and Stage IV's ray marching) counts ring coverage with an
integer sum: the same disc as the boolean mean it replaced, on any image."""

from __future__ import annotations

import numpy as np
import pytest
from anytimefusion.method import ipm
from anytimefusion.method.frames import RadarClass


def _reference(image: np.ndarray, ring_fraction: float) -> int:
    if ring_fraction <= 0:
        return 0
    coverage = (image == RadarClass.OBJECT).mean(axis=0)
    dense = np.nonzero(coverage > ring_fraction)[0]
    if dense.size == 0:
        return 0
    sparse = np.nonzero(coverage[dense[-1] :] < 0.25 * ring_fraction)[0]
    return int(dense[-1] + (sparse[0] if sparse.size else coverage.size - dense[-1]))


@pytest.mark.parametrize("seed", range(6))
def test_clutter_disc_columns_equals_the_boolean_mean(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_az, n_r = (1024, 256) if seed % 2 else (360, 97)
    img = rng.choice(
        np.array([RadarClass.EMPTY, RadarClass.NOISE, RadarClass.LAND, RadarClass.OBJECT]),
        size=(n_az, n_r),
        p=[0.8, 0.1, 0.05, 0.05],
    ).astype(np.uint8)
    disc = int(rng.integers(0, 60))
    cover = rng.random((n_az, disc)) < rng.uniform(0.2, 0.9)
    img[:, :disc][cover] = RadarClass.OBJECT
    view = img[:, ::-1][:, ::-1]  # a non-contiguous view counts the same
    for frac in (0.0, 0.1, 0.25, 0.5):
        assert ipm.clutter_disc_columns(img, frac) == _reference(img, frac)
        assert ipm.clutter_disc_columns(view, frac) == _reference(img, frac)


def test_exact_share_at_the_threshold_is_not_dense() -> None:
    img = np.zeros((8, 10), np.uint8)
    img[:2, :3] = RadarClass.OBJECT  # exactly a quarter of the rows: not more than 0.25
    assert ipm.clutter_disc_columns(img, 0.25) == 0
    img[2, :3] = RadarClass.OBJECT
    assert ipm.clutter_disc_columns(img, 0.25) == 3


def test_full_columns_do_not_overflow_the_block_counts() -> None:
    # every row OBJECT in the first 5 columns of a 2048-row image: 2048 per column, counted in
    # blocks of 255 rows (a uint8 block sum would wrap at 256)
    img = np.zeros((2048, 16), np.uint8)
    img[:, :5] = RadarClass.OBJECT
    assert ipm.clutter_disc_columns(img, 0.25) == 5
    assert ipm.clutter_disc_columns(img, 0.99) == 5
