"""Angle of repose from particles: synthetic heaps whose angle is known by construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cotcal.analysis.heap import repose_angle, synthetic_heap
from cotcal.analysis.heap_audit import draw_repose_audit, plot_repose_audit
from cotcal.analysis.heap_fit import MIN_FLANK_POINTS
from cotcal.analysis.heap_silhouette import upper_envelope
from cotcal.errors import ConfigError, MeasurementError

R = 0.0025  # sphere radius, m
H = 0.1  # heap height (20 diameters), m


def ridge(left_deg: float, right_deg: float, *, radius=0.001, height=0.02, n=200):
    """Discs centred densely on two straight lines in the plane y = 0 (a 2-D ridge).

    Seen from azimuth 0 the silhouette's upper boundary is exactly the two lines shifted
    up by ``radius / cos(angle)``, so the fitted angles must be the construction angles.
    """
    xs, zs = [], []
    for sign, angle in ((-1, left_deg), (1, right_deg)):
        t = math.tan(math.radians(angle))
        u = np.linspace(0.0, height / t, n)
        xs.append(sign * u)
        zs.append(radius + height - t * u)
    x = np.concatenate(xs)
    return x, np.zeros_like(x), np.concatenate(zs), np.full(x.size, radius)


def test_ridge_is_exact():
    x, y, z, r = ridge(35.0, 50.0)
    res = repose_angle(x, y, z, r, n_views=1)
    assert res.left_deg == pytest.approx(35.0, abs=0.02)
    assert res.right_deg == pytest.approx(50.0, abs=0.02)
    assert res.angle_deg == pytest.approx(42.5, abs=0.02)
    assert res.base == pytest.approx(0.0)
    assert res.apex_height == pytest.approx(0.022, abs=1e-5)  # top of the apex disc
    (view,) = res.per_view
    assert view["azimuth_deg"] == 0.0
    assert view["left_rms"] < 1e-5 and view["n_left"] > 50


@pytest.mark.parametrize("angle", [25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0])
def test_cone_of_spheres(angle):
    res = repose_angle(*synthetic_heap(angle, height=H, radius=R))
    assert res.angle_deg == pytest.approx(angle, abs=0.3)
    assert res.left_deg == pytest.approx(angle, abs=0.3)
    assert res.right_deg == pytest.approx(angle, abs=0.3)
    assert len(res.per_view) == 4
    assert [v["azimuth_deg"] for v in res.per_view] == [0.0, 45.0, 90.0, 135.0]
    assert res.warnings == []


@pytest.mark.parametrize("angle", [25.0, 40.0, 55.0])
def test_cone_with_position_noise(angle):
    # Gaussian noise of 0.2 r on every coordinate: the silhouette takes the maximum over
    # more candidate spheres near the toe, which lowers the angle slightly (about 0.1-0.2 deg).
    res = repose_angle(*synthetic_heap(angle, height=H, radius=R, noise=0.2 * R, seed=7))
    assert res.angle_deg == pytest.approx(angle, abs=0.3)


def test_asymmetric_heap_left_and_right():
    x, y, z, r = synthetic_heap(30.0, 45.0, height=H, radius=R)
    res = repose_angle(x, y, z, r, n_views=1)
    assert res.left_deg == pytest.approx(30.0, abs=0.3)
    assert res.right_deg == pytest.approx(45.0, abs=0.3)
    # seen from 90 deg both flanks are the gentler half's generatrix
    res90 = repose_angle(x, y, z, r, n_views=2)
    assert res90.per_view[1]["left_deg"] == pytest.approx(30.0, abs=0.3)
    assert res90.per_view[1]["right_deg"] == pytest.approx(30.0, abs=0.3)


def test_base_detection_and_override():
    x, y, z, r = synthetic_heap(40.0, height=0.05, radius=R)
    ref = repose_angle(x, y, z, r)
    assert ref.base == pytest.approx(float(np.min(z - r)))
    lifted = repose_angle(x, y, z + 1.0, r)
    assert lifted.base == pytest.approx(ref.base + 1.0)
    assert lifted.angle_deg == pytest.approx(ref.angle_deg, abs=1e-6)
    given = repose_angle(x, y, z, r, base_z=-0.01)
    assert given.base == -0.01
    assert given.apex_height == pytest.approx(ref.apex_height + ref.base + 0.01)


def test_stray_particle_beyond_the_toe_is_ignored():
    x, y, z, r = synthetic_heap(40.0, height=0.05, radius=R)
    ref = repose_angle(x, y, z, r)
    far = float(x.max()) + 0.05
    res = repose_angle(np.r_[x, far], np.r_[y, 0.0], np.r_[z, 0.03], np.r_[r, R])
    assert res.angle_deg == pytest.approx(ref.angle_deg, abs=1e-3)  # column grid shifts only


def test_non_finite_particles_are_dropped_with_a_warning():
    x, y, z, r = synthetic_heap(40.0, height=0.05, radius=R)
    z = z.copy()
    z[:3] = np.nan
    res = repose_angle(x, y, z, r)
    assert res.n_particles == x.size - 3
    assert any("3 particles with non-finite" in w for w in res.warnings)


def test_one_layer_heap_warns():
    x = np.arange(10) * 2 * R
    res = repose_angle(x, np.zeros(10), np.full(10, R), R)
    assert any("particle diameters tall" in w for w in res.warnings)


def test_empty_heap():
    with pytest.raises(MeasurementError, match="empty heap"):
        repose_angle([], [], [], [])


def test_too_few_boundary_points():
    x, y, z, r = synthetic_heap(40.0, height=0.02, radius=R)
    with pytest.raises(
        MeasurementError, match=rf">= {MIN_FLANK_POINTS} boundary points.*0 deg: \d+/\d+.*diameters tall"
    ):
        repose_angle(x, y, z, r, resolution=0.01)


@pytest.mark.parametrize("flank", [(0.8, 0.2), (-0.1, 0.5), (0.2, 1.5), (0.5,)])
def test_bad_flank(flank):
    with pytest.raises(ConfigError, match="flank"):
        repose_angle([0.0], [0.0], [0.01], [0.01], flank=flank)


def test_bad_shapes_and_views():
    with pytest.raises(ConfigError, match="same length"):
        repose_angle([0.0, 1.0], [0.0], [0.01], [0.01])
    with pytest.raises(ConfigError, match="n_views"):
        repose_angle([0.0], [0.0], [0.01], [0.01], n_views=0)


def test_upper_envelope_of_two_discs():
    grid, top = upper_envelope(np.array([0.0, 3.0]), np.array([0.0, 0.5]), np.array([1.0, 1.0]), 0.01)
    inside0 = np.abs(grid) <= 1.0
    expected = np.full(grid.shape, -np.inf)
    expected[inside0] = np.sqrt(1 - grid[inside0] ** 2)
    inside1 = np.abs(grid - 3.0) <= 1.0
    expected[inside1] = np.maximum(expected[inside1], 0.5 + np.sqrt(1 - (grid[inside1] - 3) ** 2))
    expected[~np.isfinite(expected)] = np.nan
    np.testing.assert_allclose(top, expected, equal_nan=True)
    assert np.isnan(top[(grid > 1.0) & (grid < 2.0)]).all()


def test_to_dict_keys():
    res = repose_angle(*ridge(40.0, 40.0), n_views=1)
    d = res.to_dict()
    assert {"angle_deg", "left_deg", "right_deg", "per_view", "n_particles", "warnings"} <= set(d)
    assert "profiles" not in d


def test_audit_plot(tmp_path):
    res = repose_angle(*synthetic_heap(40.0, height=0.04, radius=R), n_views=3)
    out = plot_repose_audit(res, tmp_path / "audit.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fast_audit_draws_every_view_and_the_red_flank_lines(tmp_path):
    from PIL import Image

    res = repose_angle(*synthetic_heap(40.0, height=0.04, radius=R), n_views=3)
    out = draw_repose_audit(res, tmp_path / "audit.png", title="t", panel_px=(300, 200))
    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert image.shape[1] == 2 * 300 and image.shape[0] > 2 * 200  # 3 views on a 2-column grid
    red = (image[..., 0] > 180) & (image[..., 1] < 80) & (image[..., 2] < 80)
    grey = (image == 190).all(axis=-1)
    # each panel has its discs and both fitted flank lines (the 4th panel slot stays blank)
    for k in range(3):
        rows = slice(26 + (k // 2) * 220, 26 + (k // 2 + 1) * 220)
        cols = slice((k % 2) * 300, (k % 2 + 1) * 300)
        assert red[rows, cols].sum() > 50 and grey[rows, cols].sum() > 1000
    assert red[26 + 220:, 300:].sum() == 0


@pytest.mark.parametrize("seed", range(12))
def test_all_views_in_one_pass_give_each_views_envelope_bit_for_bit(seed):
    from cotcal.analysis.heap_silhouette import upper_envelopes

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    x, y = rng.normal(0.0, 0.05, n), rng.normal(0.0, 0.05, n)
    z = rng.random(n) * 0.1
    # radii from below a column width (a disc marks only the column of its centre) up
    r = rng.choice([0.0005, 0.002, 0.004], n) * rng.uniform(0.5, 1.5, n)
    du = float(rng.choice([0.0004, 0.001, 0.003]))
    thetas = np.radians(180.0 * np.arange(8) / 8)
    us = x * np.cos(thetas)[:, None] + y * np.sin(thetas)[:, None]
    for u, (grid, top) in zip(us, upper_envelopes(us, z, r, du), strict=True):
        want_grid, want_top = upper_envelope(u, z, r, du)
        np.testing.assert_array_equal(grid, want_grid)
        np.testing.assert_array_equal(top, want_top)


@pytest.mark.parametrize("angle", [28.0, 40.0, 55.0])
def test_repose_angle_is_the_view_by_view_measurement(angle):
    """The batched views against one view at a time (x cos + y sin, envelope, fits)."""
    from cotcal.analysis.heap_fit import split_and_fit

    x, y, z, r = synthetic_heap(angle, height=0.04, radius=R, noise=0.0004, seed=3)
    res = repose_angle(x, y, z, r, base_z=0.0, n_views=8)
    du = max(float(r.min()) / 10.0, (max(np.ptp(x), np.ptp(y)) + 2 * r.max()) * math.sqrt(2) / 50_000)
    for k, view in enumerate(res.per_view):
        theta = math.radians(180.0 * k / 8)
        grid, top = upper_envelope(x * math.cos(theta) + y * math.sin(theta), z, r, du)
        numbers, _ = split_and_fit(grid, top, 0.0, 0.2, 0.8, "v", [], bridge=4.0 * float(np.median(r)))
        assert (view["left_deg"], view["right_deg"]) == (numbers["left_deg"], numbers["right_deg"])
