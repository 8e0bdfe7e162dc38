"""Angle of repose of random packings inside cones (issue #16, point 2).

The heaps are polydisperse spheres (radius 2.5-3.5 mm, 2-4 k of them) packed by random
sequential addition (RSA) inside a cone: surface layer first, every sphere touching the
cone, then the interior (:func:`heap_kinds.rsa_cone_heap`, the ``filled`` kind of
``test_heap_kinds.py``). The heap's angle is that of the cone the outer particle surfaces
touch, which is the container cone by construction. The fit through the raw silhouette
boundary read 0.12-0.25 deg low on these heaps (-0.15 to -0.23 deg on average per angle);
the fit through the bridged boundary (:func:`cotcal.analysis.heap_fit.bridge_dips`, #16)
0.00-0.05 deg low; the tangent fit through the anchored hull (#22) reads 0.000-0.014 deg low.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cotcal.analysis.heap import repose_angle
from cotcal.analysis.heap_fit import bridge_dips
from cotcal.analysis.heap_silhouette import upper_envelope
from tests.unit.analysis.heap_kinds import R_MAX, R_MIN, generated

ANGLES = [28.0, 36.5, 47.46, 55.0]
SEEDS = [0, 1, 2]


@pytest.fixture(scope="module")
def heaps():
    """``heaps(angle, seed)``: ``x, y, z, r, base_radius`` of a filled-surface heap (built once)."""
    return lambda angle, seed: generated("filled", angle, seed)


def test_generator_packs_non_overlapping_spheres_inside_the_cone(heaps):
    from scipy.spatial import cKDTree

    angle = 36.5
    x, y, z, r, base_r = heaps(angle, 0)
    t = math.radians(angle)
    assert 2000 <= x.size <= 4000
    assert r.min() >= R_MIN and r.max() <= R_MAX
    centres = np.column_stack([x, y, z])
    i, j = cKDTree(centres).query_pairs(2 * R_MAX, output_type="ndarray").T
    assert np.all(np.linalg.norm(centres[i] - centres[j], axis=1) >= r[i] + r[j] - 1e-12)
    # distance of each sphere to the cone surface, minus its radius: >= 0, 0 when touching
    clearance = ((base_r - np.hypot(x, y)) * math.tan(t) - z) * math.cos(t) - r
    assert clearance.min() > -1e-12 and (z - r).min() > -1e-12
    touching = clearance < 1e-9
    coverage = np.sum(math.pi * r[touching] ** 2) / (math.pi * base_r**2 / math.cos(t))
    assert coverage > 0.38  # RSA jamming of discs is 0.547


@pytest.mark.parametrize("angle", ANGLES)
def test_random_packing_in_a_cone_reads_the_cone_angle(heaps, angle):
    # The measurement `cotcal measure repose` makes (4 views, flank 0.2-0.8, base min(z - r)).
    # Each heap must be within 0.15 deg (the requirement, per file); the mean of the
    # seeds, i.e. the extractor's bias, within 0.075 deg. The extractor's scatter between
    # heaps is ~0.01 deg here, so neither bound is at the mercy of one heap's sampling; the
    # raw-boundary fit failed both (errors -0.12 to -0.25, means -0.15 to -0.23 deg).
    errors = []
    for seed in SEEDS:
        x, y, z, r, _ = heaps(angle, seed)
        res = repose_angle(x, y, z, r)
        assert res.warnings == []
        errors.append(res.angle_deg - angle)
        assert res.angle_deg == pytest.approx(angle, abs=0.15), f"seed {seed}"
    assert abs(np.mean(errors)) <= 0.075, errors


def test_bridging_lifts_the_boundary_only_in_dips():
    # a row of touching discs along a 30 deg line: the bridged boundary is their common
    # tangent, the raw one dips between them
    t = math.radians(30.0)
    s = np.arange(12) * 2.0
    u, z = s * math.cos(t), s * math.sin(t)
    grid, top = upper_envelope(u, z, np.ones(u.size), 0.01)
    bridged = bridge_dips(grid, top, 4.0)
    finite = np.isfinite(top)
    assert np.array_equal(np.isfinite(bridged), finite)
    assert np.all(bridged[finite] >= top[finite]) and np.nanmax(bridged) == np.nanmax(top)
    inner = (grid > u[1]) & (grid < u[-2])
    tangent = grid[inner] * math.tan(t) + 1.0 / math.cos(t)
    np.testing.assert_allclose(bridged[inner], tangent, atol=2e-4)
    assert np.max(tangent - top[inner]) > 0.1
    # NaN columns stay NaN and split the boundary
    gap = top.copy()
    gap[300:320] = np.nan
    out = bridge_dips(grid, gap, 4.0)
    assert np.isnan(out[300:320]).all() and np.all(out[np.isfinite(gap)] >= gap[np.isfinite(gap)])


def test_fitted_boundary_is_kept_for_the_audit(heaps):
    x, y, z, r, _ = heaps(36.5, 0)
    res = repose_angle(x, y, z, r, n_views=1)
    (prof,) = res.profiles
    finite = np.isfinite(prof.top)
    assert prof.fitted is not None
    assert np.all(prof.fitted[finite] >= prof.top[finite])
