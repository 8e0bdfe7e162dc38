"""Angle of repose on heaps of three kinds whose angle is known by construction (issue #22).

The kinds (:mod:`heap_kinds`): ``filled`` (random sequential addition inside a cone, surface layer
first), ``sparse`` (plain random sequential addition: the free surface is sparse, about 5 % of the
cone is covered by spheres within a tenth of a radius of it) and ``wall`` (real LIGGGHTS packings
settled against a fixed conical funnel wall, ``tests/data/heaps/``). 3 seeds per synthetic kind,
one LIGGGHTS heap per angle, at 28, 36.5, 47.46 and 55 deg: 28 heaps.

Error read - true (deg), the measurement ``cotcal measure repose`` makes (4 views, flank 0.2-0.8),
mean over the seeds (worst heap):

================  =================  =================  =================  =================
kind, extractor   28                 36.5               47.46              55
================  =================  =================  =================  =================
filled, bridged   -0.023 (-0.040)    -0.017 (-0.025)    -0.040 (-0.050)    -0.036 (-0.042)
sparse, bridged   -0.190 (-0.316)    -0.147 (-0.372)    -0.183 (-0.313)    -0.267 (-0.389)
wall, bridged     -0.035             -0.018             -0.045             -0.028
filled, tangent   -0.002 (-0.004)    -0.001 (-0.003)    -0.008 (-0.014)    -0.008 (-0.010)
sparse, tangent   +0.018 (+0.030)    -0.002 (-0.131)    -0.051 (-0.106)    -0.058 (-0.087)
wall, tangent     +0.004             +0.010             -0.017             -0.006
================  =================  =================  =================  =================

"bridged" is the fit before #22 (dips bridged over 2 median diameters): 8 of the 28 heaps beyond
0.15 deg, mean -0.101 deg. "tangent" is the anchored hull (:func:`cotcal.analysis.heap_fit.flank_hull`):
every heap within 0.131 deg, mean -0.012 deg. Held out while the fit was chosen: the 28 and 55 deg
LIGGGHTS heaps and synthetic seeds 100-104 (40 heaps). On those the tangent reads -0.013 deg on
average and 39 of 40 within 0.15 deg: one sparse 55 deg heap reads -0.199 deg with 4 views
(-0.115 with 8; all 20 sparse ones within 0.115 with 8 views). The bridged fit: -0.105 deg, 10 of
40 beyond 0.15.
"""

from __future__ import annotations

import functools
import math
import re

import numpy as np
import pytest

from cotcal.analysis.heap import repose_angle
from cotcal.analysis.heap_fit import flank_hull
from cotcal.analysis.heap_silhouette import upper_envelope
from tests.unit.analysis.heap_kinds import (
    ANGLES,
    KINDS,
    R_MAX,
    R_MIN,
    WALL_DUMP,
    generated,
    heap,
    seeds_of,
    wall_dumps,
)

#: Each heap must read within this of its angle (deg); the mean over all heaps within half of it.
TOLERANCE = 0.15


@functools.cache
def error(kind: str, angle: float, seed: int) -> float:
    res = repose_angle(*heap(kind, angle, seed))
    assert res.warnings == [], (kind, angle, seed, res.warnings)
    flanks = [view[side] for view in res.per_view for side in ("left_deg", "right_deg")]
    assert all(map(math.isfinite, flanks)), (kind, angle, seed, flanks)  # no flank left out
    return res.angle_deg - angle


def bias_table() -> str:
    """Error per kind and angle (mean over seeds, worst heap in brackets), as printed by the tests."""
    width = 18
    lines = ["angle of repose error, read - true (deg): mean over seeds (worst heap)",
             "kind    " + "".join(f"{a:>{width}g}" for a in ANGLES) + f"{'kind mean':>{width}}"]
    for kind in KINDS:
        cells, every = [], []
        for angle in ANGLES:
            errs = [error(kind, angle, s) for s in seeds_of(kind)]
            every += errs
            worst = max(errs, key=abs)
            cells.append(f"{np.mean(errs):+.3f} ({worst:+.3f})" if len(errs) > 1 else f"{errs[0]:+.3f}")
        lines.append(f"{kind:8s}" + "".join(f"{c:>{width}}" for c in cells) + f"{np.mean(every):>+{width}.3f}")
    every = [error(k, a, s) for k in KINDS for a in ANGLES for s in seeds_of(k)]
    lines.append(f"all {len(every)} heaps: mean {np.mean(every):+.3f}, worst {max(every, key=abs):+.3f}")
    return "\n".join(lines)


def test_sparse_generator_packs_spheres_inside_the_cone_with_few_on_it():
    from scipy.spatial import cKDTree

    angle = 36.5
    x, y, z, r, base_r = generated("sparse", angle, 0)
    t = math.radians(angle)
    assert 2000 <= x.size <= 4000
    assert r.min() >= R_MIN and r.max() <= R_MAX
    centres = np.column_stack([x, y, z])
    i, j = cKDTree(centres).query_pairs(2 * R_MAX, output_type="ndarray").T
    assert np.all(np.linalg.norm(centres[i] - centres[j], axis=1) >= r[i] + r[j])
    clearance = ((base_r - np.hypot(x, y)) * math.tan(t) - z) * math.cos(t) - r
    assert clearance.min() >= 0 and (z - r).min() >= 0
    near = clearance < 0.1 * R_MIN
    coverage = np.sum(math.pi * r[near] ** 2) / (math.pi * base_r**2 / math.cos(t))
    assert coverage < 0.1  # the filled kind: > 0.38 of the cone touched


@pytest.mark.parametrize("angle", ANGLES)
def test_liggghts_heaps_rest_against_their_wall(angle):
    # the fixture is what make_cone_wall_heaps.py wrote: the name says deck, LIGGGHTS version, date
    path = wall_dumps()[angle]
    assert WALL_DUMP.match(path.name) and re.search(r"\.20\d{6}\.", path.name)
    x, y, z, r, floor_z = generated("wall", angle)
    assert 1800 <= x.size <= 2200
    assert set(np.round(r * 1e5).astype(int)) == {250, 275, 300, 325, 350}
    # distance of each sphere's surface from the funnel wall (turned over: the flank)
    t = math.radians(angle)
    clearance = (0.005 + (floor_z - z) / math.tan(t) - np.hypot(x, y)) * math.sin(t) - r
    assert clearance.min() > -60e-6  # pressed into the wall by at most 60 um (the contact overlap)
    assert np.sum(np.abs(clearance) < 20e-6) > 400  # resting on it: the angle is the wall's


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("angle", ANGLES)
def test_each_heap_reads_its_cone_angle(kind, angle):
    for seed in seeds_of(kind):
        assert abs(error(kind, angle, seed)) <= TOLERANCE, f"{kind} {angle} seed {seed}\n{bias_table()}"


def test_bias_over_all_kinds_and_angles():
    table = bias_table()
    print("\n" + table)
    every = [error(k, a, s) for k in KINDS for a in ANGLES for s in seeds_of(k)]
    assert abs(np.mean(every)) <= TOLERANCE / 2, table
    for kind in KINDS:  # no kind may lean on the others
        assert abs(np.mean([error(kind, a, s) for a in ANGLES for s in seeds_of(kind)])) <= TOLERANCE / 2, table


def _ring(rho, z, r):
    phi = np.linspace(0.0, 2.0 * math.pi, int(2 * math.pi * rho / (2.2 * r)), endpoint=False)
    return rho * np.cos(phi), rho * np.sin(phi), np.full(phi.size, z), np.full(phi.size, r)


@pytest.mark.parametrize("angle", [28.0, 47.46])
def test_a_skirt_on_the_base_does_not_tilt_the_flanks(angle):
    # Spheres spread on the base around the toe (one layer, then a second on top) stand above the
    # flank's line: a hull anchored on them read 1.3-5.6 deg low. The flank ends where they begin.
    x, y, z, r = heap("filled", angle, 0)
    rr = 0.003
    toe = float(np.max(np.hypot(x, y)))  # the outermost sphere, at the foot of the flank
    one = [_ring(toe + 2 * rr * k, rr, rr) for k in (1, 2, 3)]
    two = one + [_ring(toe + 2 * rr * k - rr, rr * (1 + math.sqrt(3)), rr) for k in (1, 2)]
    plain = error("filled", angle, 0)
    for extra in (one, two):
        parts = [np.concatenate([a, *(e[i] for e in extra)]) for i, a in enumerate((x, y, z, r))]
        res = repose_angle(*parts)
        assert res.angle_deg - angle == pytest.approx(plain, abs=0.05)


def test_flank_hull_is_the_tangent_to_the_outer_tops_and_stops_at_a_skirt():
    # discs along a 30 deg line, every other one sunk by half a radius, the apex at the right; one
    # disc lies beyond the toe, above the line's continuation (a skirt)
    t = math.radians(30.0)
    s = np.arange(14) * 2.0
    u, zc = s * math.cos(t), s * math.sin(t) - 0.5 * (np.arange(14) % 2)
    u, zc = np.r_[-1.8, u], np.r_[-0.2, zc]
    grid, top = upper_envelope(u, zc, np.ones(u.size), 0.01)
    apex = int(np.nanargmax(top))
    band = (grid > u[3]) & (grid < u[10])
    slope = math.tan(t)  # the first estimate (the fit through the bridged boundary)
    fit = np.array([slope, 0.0])
    hull, anchored = flank_hull(grid, top, band, fit, apex, 0)
    inner = (grid > u[2]) & (grid < u[-3])
    tangent = grid[inner] * math.tan(t) + 1.0 / math.cos(t)  # the line the raised discs touch
    np.testing.assert_allclose(hull[inner], tangent, atol=2e-3)
    assert grid[anchored][0] > -1.8  # the skirt disc's top is left out
    assert np.all(hull[anchored] >= top[anchored] - 1e-12)
