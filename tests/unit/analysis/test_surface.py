"""Exposed fraction on hand-made layers whose answers are known."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from cotcal.analysis.surface import exposed_fraction, plot_top_view, rasterise_top_view
from cotcal.errors import ConfigError, MeasurementError

RES = 0.015  # residue radius, m
PX = 0.0005  # fine pixel for geometric checks, m


def lens_area(r1: float, r2: float, d: float) -> float:
    """Area of the intersection of two discs (radii r1, r2, centre distance d)."""
    if d >= r1 + r2:
        return 0.0
    if d <= abs(r1 - r2):
        return math.pi * min(r1, r2) ** 2
    a1 = r1**2 * math.acos((d**2 + r1**2 - r2**2) / (2 * d * r1))
    a2 = r2**2 * math.acos((d**2 + r2**2 - r1**2) / (2 * d * r2))
    a3 = 0.5 * math.sqrt((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2))
    return a1 + a2 - a3


def test_residue_alone_is_exposed():
    res = exposed_fraction([0.0], [0.0], [RES], [RES], [True], [0.002])
    assert res.fraction_by_mass == 1.0
    assert res.exposed_mask.tolist() == [True]
    assert res.visible_fraction.tolist() == [1.0]
    assert (res.n_target, res.n_exposed) == (1, 1)
    # the disc covers about pi r^2 / pixel^2 pixels, each labelled with particle 0
    assert (res.top_view == 0).sum() == pytest.approx(math.pi * RES**2 / 0.0025**2, rel=0.1)


def test_residue_under_a_large_sphere_is_buried():
    # stalk sphere of r = 20 mm resting on top of the residue
    res = exposed_fraction(
        [0.0, 0.0], [0.0, 0.0], [RES, 2 * RES + 0.02], [RES, 0.02], [True, False], [0.002, 0.005]
    )
    assert res.fraction_by_mass == 0.0
    assert res.visible_fraction.tolist() == [0.0]
    assert res.exposed_mask.tolist() == [False]
    assert not (res.top_view == 0).any()


@pytest.mark.parametrize("offset", [0.6, 1.0, 1.4])
def test_partly_covered_visible_share_matches_lens_area(offset):
    d = offset * RES
    res = exposed_fraction(
        [0.0, d], [0.0, 0.0], [RES, 0.05], [RES, RES], [True, False], 1.0, pixel=PX
    )
    expected = 1.0 - lens_area(RES, RES, d) / (math.pi * RES**2)
    assert res.visible_fraction[0] == pytest.approx(expected, abs=0.01)


def test_half_covered_depends_on_threshold():
    # an equal sphere centred 0.8 r away and above hides half of the residue's disc
    d = 0.8 * RES
    args = ([0.0, d], [0.0, 0.0], [RES, 0.05], [RES, RES], [True, False], [0.002, 0.002])
    assert 1.0 - lens_area(RES, RES, d) / (math.pi * RES**2) == pytest.approx(0.5, abs=0.01)
    for threshold, eta in ((0.25, 1.0), (0.4, 1.0), (0.6, 0.0), (0.75, 0.0)):
        res = exposed_fraction(*args, pixel=PX, visible_threshold=threshold)
        assert res.fraction_by_mass == eta, threshold
        assert res.visible_fraction[0] == pytest.approx(0.5, abs=0.01)


def test_residue_on_top_of_a_stalk_layer():
    gx, gy = np.meshgrid(np.arange(-4, 5) * 0.01, np.arange(-4, 5) * 0.01)
    x = np.r_[gx.ravel(), 0.0]
    y = np.r_[gy.ravel(), 0.0]
    z = np.r_[np.full(gx.size, 0.005), 0.01 + RES]
    r = np.r_[np.full(gx.size, 0.005), RES]
    target = np.r_[np.zeros(gx.size, bool), True]
    res = exposed_fraction(x, y, z, r, target, 1.0)
    assert res.fraction_by_mass == 1.0 and res.target_index.tolist() == [gx.size]


def test_eight_by_eight_layout():
    """64 residues on an 8 x 8 grid; stalk spheres lie on top of the ones where i + j is odd.

    Masses grow with the index, so eta is the even-cell mass over the total mass.
    """
    spacing = 0.05
    i, j = np.meshgrid(np.arange(8), np.arange(8), indexing="ij")
    i, j = i.ravel(), j.ravel()
    xr, yr = i * spacing, j * spacing
    mass_r = 0.001 * (1 + np.arange(64))
    covered = (i + j) % 2 == 1
    # a cover sphere of r = 18 mm resting on each covered residue hides all of it
    xc, yc = xr[covered], yr[covered]
    x = np.r_[xr, xc]
    y = np.r_[yr, yc]
    z = np.r_[np.full(64, RES), np.full(covered.sum(), 2 * RES + 0.018)]
    r = np.r_[np.full(64, RES), np.full(covered.sum(), 0.018)]
    target = np.r_[np.ones(64, bool), np.zeros(covered.sum(), bool)]
    mass = np.r_[mass_r, np.full(covered.sum(), 0.01)]
    res = exposed_fraction(x, y, z, r, target, mass)
    assert res.n_target == 64 and res.n_exposed == 32
    np.testing.assert_array_equal(res.exposed_mask, ~covered)
    assert res.fraction_by_mass == pytest.approx(mass_r[~covered].sum() / mass_r.sum())
    assert res.target_mass == pytest.approx(mass_r.sum())
    assert set(res.to_dict()) >= {"fraction", "n_target", "n_exposed", "warnings"}


def test_rasterise_heights_are_sphere_caps():
    label, height, disc, extent = rasterise_top_view(
        np.array([0.0]), np.array([0.0]), np.array([1.0]), np.array([0.5]), pixel=0.1
    )
    assert label.shape == (10, 10) and disc[0] == (label == 0).sum()
    cx = extent[0] + (np.arange(10) + 0.5) * 0.1
    xx, yy = np.meshgrid(cx, cx)
    inside = xx**2 + yy**2 <= 0.25
    cap = 1.0 + np.sqrt(np.maximum(0.25 - xx**2 - yy**2, 0.0))
    np.testing.assert_allclose(height[inside], cap[inside])
    assert np.isnan(height[~inside]).all() and (label[~inside] == -1).all()


def test_sphere_smaller_than_a_pixel_still_counts():
    res = exposed_fraction(
        [0.0, 0.05], [0.0, 0.0], [0.001, 0.01], [0.001, 0.01], [True, False], 1.0, pixel=0.01
    )
    assert res.visible_fraction[0] == 1.0
    assert any("under 2 pixels" in w for w in res.warnings)


def test_eight_thousand_spheres_is_fast():
    rng = np.random.default_rng(3)
    n = 7625
    x = np.r_[rng.uniform(0, 0.9, n), rng.uniform(0, 0.9, 34)]
    y = np.r_[rng.uniform(0, 2.0, n), rng.uniform(0, 2.0, 34)]
    z = np.r_[rng.uniform(0.0, 0.08, n), rng.uniform(0.0, 0.08, 34)]
    r = np.r_[np.full(n, 0.005), np.full(34, RES)]
    target = np.r_[np.zeros(n, bool), np.ones(34, bool)]
    t0 = time.perf_counter()
    res = exposed_fraction(x, y, z, r, target, 1.0)
    assert time.perf_counter() - t0 < 3.0
    assert 0.0 < res.fraction_by_mass <= 1.0
    # grid spans the discs' bounding box (0.93 x 2.03 m) at 2.5 mm
    assert abs(res.top_view.shape[0] - 812) <= 10 and abs(res.top_view.shape[1] - 372) <= 10


def test_errors():
    with pytest.raises(MeasurementError, match="none of the 2 particles is a target"):
        exposed_fraction([0, 1], [0, 0], [0, 0], 0.1, [False, False], 1.0)
    with pytest.raises(MeasurementError, match="total target mass"):
        exposed_fraction([0], [0], [0], 0.1, [True], 0.0)
    with pytest.raises(ConfigError, match="pixel"):
        exposed_fraction([0], [0], [0], 0.1, [True], 1.0, pixel=0.0)
    with pytest.raises(ConfigError, match="visible_threshold"):
        exposed_fraction([0], [0], [0], 0.1, [True], 1.0, visible_threshold=1.5)
    with pytest.raises(ConfigError, match="too large"):
        exposed_fraction([0, 100], [0, 100], [0, 0], 0.1, [True, True], 1.0, pixel=1e-3)


def test_plot_top_view(tmp_path):
    res = exposed_fraction(
        [0.0, 0.0, 0.08],
        [0.0, 0.0, 0.0],
        [RES, 0.05, RES],
        [RES, 0.02, RES],
        [True, False, True],
        1.0,
    )
    out = plot_top_view(res, tmp_path / "top.png")
    assert out.read_bytes()[:4] == b"\x89PNG"
