"""Angle of repose of a DEM heap, measured like the paper's image method.

The heap is looked at from ``n_views`` horizontal directions. In each view the
particles are projected onto the vertical plane: the silhouette is the union of
discs of radius ``r`` centred at ``(u, z)``, where ``u`` is the horizontal coordinate
in the image plane. Its upper boundary is computed exactly, column by column
(``top(u) = max_i z_i + sqrt(r_i**2 - (u - u_i)**2)``) on a grid finer than the
smallest particle. The boundary is split at the apex (its highest column); on each
side a straight line is fitted by least squares to the boundary points whose height
above the base lies between ``flank[0]`` and ``flank[1]`` of the apex height (the
rounded apex and the toe are left out). The side angle is ``atan(|slope|)``; the
angle of repose is the mean over both sides of all views.

The heap's angle is that of the cone the outer particle surfaces touch, so each line is the
tangent to the flank's outermost particle tops, not a fit through the raw boundary. The raw
boundary dips between the particles that reach the surface, and the dips deepen towards the
apex: a sphere on the cone at distance ``rho`` from the axis and ``y`` off the silhouette plane
projects ``y**2 sin(angle) / (2 rho)`` below the cone's outline, so near the axis fewer spheres
come close to it. A fit through the raw boundary read 0.1-0.4 deg low on random packings inside
cones; one through the boundary with only its narrow dips bridged (two particle diameters,
:func:`cotcal.analysis.heap_fit.bridge_dips`) read 0.02-0.05 deg low where the surface layer is
filled, but up to 0.4 deg low where it is sparse (plain random sequential addition: the tops
that reach the cone lie tens of millimetres apart). So each flank is fitted twice:

1. through the bridged boundary, which finds the flank (its slope and its band columns);
2. through the upper convex hull of the boundary (:func:`cotcal.analysis.heap_fit.flank_hull`),
   the envelope of every line the outer tops support, anchored beyond the band: up to the apex,
   and towards the toe for as long as the boundary stays under the band's tangent line. Where
   it rises above it (a skirt of particles spread on the base, a concave toe) the flank has
   ended; a hull anchored there would tilt the flank by degrees.

On heaps of known angle (``tests/unit/analysis/test_heap_kinds.py``: filled and sparse random
packings inside cones, LIGGGHTS packings settled against a conical wall; 28-55 deg) this reads
within 0.13 deg of the angle, -0.012 deg on average.

View ``k`` has azimuth ``theta_k = 180 deg * k / n_views``; its image axis is
``u = x cos(theta_k) + y sin(theta_k)`` and its *left* side is the side of negative
``u`` (for one view, ``left`` is the ``-x`` flank and ``right`` the ``+x`` flank).

Functions
---------
:func:`repose_angle`
    The measurement, from particle arrays.
:func:`cotcal.analysis.heap_fit.flank_hull`
    A flank's boundary replaced by its anchored upper convex hull (the tangent to its tops).
:func:`synthetic_heap`
    Spheres on a cone of known (possibly asymmetric) slopes, to check the extractor.
:func:`cotcal.analysis.heap_audit.plot_repose_audit`
    Audit PNG: silhouette, extracted boundary and fitted lines per view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cotcal.analysis.heap_fit import ViewProfile, check_flank, combine, split_and_fit
from cotcal.analysis.heap_silhouette import upper_envelopes
from cotcal.errors import ConfigError, MeasurementError

__all__ = ["ReposeResult", "repose_angle", "synthetic_heap"]


#: The first fit that finds each flank bridges the silhouette's dips up to this many median
#: particle diameters (the tangent fit then bridges every dip of the flank).
BRIDGE_DIAMETERS = 2.0


_MAX_COLUMNS = 50_000


@dataclass(frozen=True, eq=False)
class ReposeResult:
    """Angle of repose and how it was obtained.

    Attributes
    ----------
    angle_deg : float
        Mean of the side angles over both sides of all views, degrees.
    left_deg, right_deg : float
        Mean left / right side angle over the views, degrees (NaN if no view had
        enough points on that side).
    per_view : list of dict
        One dict per view: ``azimuth_deg``, ``left_deg``, ``right_deg``,
        ``n_left``, ``n_right`` (points fitted), ``left_rms``, ``right_rms`` (RMS
        residual of the line fit, same unit as heights).
    n_particles : int or None
        Particles used (None for a photo).
    apex_height : float
        Highest boundary point above the base (metres, or pixels for a photo).
    base : float
        Base height (``min(z - r)`` unless given; for a photo, the image row of the
        lowest heap pixel counted upwards from the bottom of the image).
    warnings : list of str
        Diagnostics (dropped particles, a very low heap, a missing side ...).
    profiles : list of ViewProfile
        Boundary data for :func:`plot_repose_audit`.
    """

    angle_deg: float
    left_deg: float
    right_deg: float
    per_view: list[dict]
    n_particles: int | None
    apex_height: float
    base: float
    warnings: list[str] = field(default_factory=list)
    profiles: list[ViewProfile] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        """JSON-ready summary (no profile arrays)."""
        return {
            "angle_deg": self.angle_deg,
            "left_deg": self.left_deg,
            "right_deg": self.right_deg,
            "per_view": self.per_view,
            "n_particles": self.n_particles,
            "apex_height": self.apex_height,
            "base": self.base,
            "warnings": list(self.warnings),
        }


def repose_angle(
    x,
    y,
    z,
    radius,
    *,
    base_z: float | None = None,
    n_views: int = 4,
    flank: tuple[float, float] = (0.2, 0.8),
    resolution: float | None = None,
) -> ReposeResult:
    """Angle of repose of a heap of spheres from its side silhouettes.

    Parameters
    ----------
    x, y, z : (n,) array_like of float, metres
        Particle centres (z vertical, up). Filter moving or stray particles before.
    radius : (n,) array_like of float, metres, or a scalar
        Particle radii.
    base_z : float, optional, metres
        Height of the base plane. Default: the lowest particle bottom ``min(z - r)``.
    n_views : int
        Number of viewing azimuths, evenly spread over 180 deg (each view gives a
        left and a right flank).
    flank : (float, float)
        Fitted height band, as fractions of the apex height above the base.
    resolution : float, optional, metres
        Column width of the boundary profile. Default: a tenth of the smallest
        radius (at most 50 000 columns per view).

    Notes
    -----
    Each line is the tangent to the flank's outermost particle tops: fitted to the flank's
    anchored upper convex hull (:func:`cotcal.analysis.heap_fit.flank_hull`), after a first fit
    through the boundary bridged over ``BRIDGE_DIAMETERS`` median diameters has found the
    flank. The angle is that of the cone the particle tops touch. ``per_view`` RMS residuals
    are those of the hull (how far the hull bends from a straight flank).

    Returns
    -------
    ReposeResult
        ``angle_deg`` (mean over all flanks), ``left_deg``, ``right_deg``,
        ``per_view``, ``apex_height`` (m), ``profiles`` for the audit plot.

    Raises
    ------
    MeasurementError
        No particles, a heap lying below the base, or no flank with at least
        ``MIN_FLANK_POINTS`` boundary points in the height band.
    ConfigError
        Bad ``flank``, ``n_views``, ``resolution`` or array shapes.

    Examples
    --------
    >>> x, y, z, r = synthetic_heap(40.0, height=0.08, radius=0.002)
    >>> res = repose_angle(x, y, z, r)
    >>> round(res.angle_deg)
    40
    """
    lo, hi = check_flank(flank)
    if int(n_views) != n_views or n_views < 1:
        raise ConfigError(f"n_views must be a positive integer, got {n_views!r}")
    n_views = int(n_views)
    x, y, z = (np.asarray(a, dtype=float).ravel() for a in (x, y, z))
    r = np.broadcast_to(np.asarray(radius, dtype=float), x.shape).ravel() if x.size else x
    if not (x.shape == y.shape == z.shape == r.shape):
        raise ConfigError(
            f"x, y, z and radius must have the same length, got {x.size}, {y.size}, {z.size}, "
            f"{np.size(radius)}"
        )
    warnings: list[str] = []
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & np.isfinite(r) & (r > 0)
    if not ok.all():
        warnings.append(
            f"{int((~ok).sum())} particles with non-finite position or radius <= 0 left out"
        )
        x, y, z, r = x[ok], y[ok], z[ok], r[ok]
    if x.size == 0:
        raise MeasurementError("angle of repose undefined: empty heap (no particles)")
    base = float(np.min(z - r)) if base_z is None else float(base_z)
    if resolution is None:
        span = max(float(np.ptp(x)), float(np.ptp(y))) + 2 * float(r.max())
        du = max(float(r.min()) / 10.0, span * math.sqrt(2) / _MAX_COLUMNS)
    else:
        du = float(resolution)
        if not du > 0:
            raise ConfigError(f"resolution must be > 0, got {resolution!r}")
    bridge = BRIDGE_DIAMETERS * 2.0 * float(np.median(r))
    apex_all = float(np.max(z + r))
    if apex_all <= base:
        raise MeasurementError(
            f"angle of repose undefined: the highest particle top ({apex_all:.4g}) is not above "
            f"the base ({base:.4g})"
        )

    per_view: list[dict] = []
    profiles: list[ViewProfile] = []
    heights = []
    azimuths = [180.0 * k / n_views for k in range(n_views)]
    thetas = [math.radians(a) for a in azimuths]
    # every view's image coordinate, element by element as x * cos + y * sin of that view
    us = x * np.array([math.cos(t) for t in thetas])[:, None] + y * np.array([math.sin(t) for t in thetas])[:, None]
    envelopes = upper_envelopes(us, z, r, du)
    for azimuth, u, (grid, top) in zip(azimuths, us, envelopes, strict=True):
        numbers, pieces = split_and_fit(
            grid, top, base, lo, hi, f"view {azimuth:g} deg", warnings, bridge=bridge
        )
        per_view.append({"azimuth_deg": azimuth, **numbers})
        profiles.append(
            ViewProfile(azimuth_deg=azimuth, discs=np.column_stack([u, z, r]), **pieces)
        )
        heights.append(pieces["apex_top"] - base)

    apex_height = float(max(heights))
    diameter = 2.0 * float(np.median(r))
    angle, left, right = combine(
        per_view,
        "any view",
        f"; the heap is {apex_height / diameter:.1f} particle diameters tall "
        f"({x.size} particles)",
    )
    if apex_height < 2.5 * diameter:
        warnings.append(
            f"heap is only {apex_height / diameter:.1f} particle diameters tall: the boundary is "
            "a few particle outlines and the angle reflects their shape more than a slope"
        )
    return ReposeResult(
        angle_deg=angle,
        left_deg=left,
        right_deg=right,
        per_view=per_view,
        n_particles=int(x.size),
        apex_height=apex_height,
        base=base,
        warnings=warnings,
        profiles=profiles,
    )


def synthetic_heap(
    left_deg: float,
    right_deg: float | None = None,
    *,
    height: float = 0.1,
    radius: float = 0.0025,
    spacing: float | None = None,
    noise: float = 0.0,
    seed: int = 12345,
):
    """Spheres whose centres cover a cone of known slope (for testing the extractor).

    The centres are spread evenly (sunflower pattern) over the cone surface
    ``z = radius + tan(alpha) * (R - rho)``, so the spheres rest on ``z = 0`` at the
    toe. With ``right_deg`` different from ``left_deg`` the flank on ``x < 0`` has
    ``left_deg`` and the flank on ``x > 0`` has ``right_deg`` (as seen by view 0 of
    :func:`repose_angle`).

    Parameters
    ----------
    left_deg, right_deg : float, degrees
        Slopes of the ``x < 0`` and ``x > 0`` halves (``right_deg`` defaults to
        ``left_deg``).
    height : float, metres
        Height of the centre surface from the toe centres to the apex.
    radius : float, metres
        Sphere radius.
    spacing : float, metres, optional
        Mean distance between neighbouring centres (default ``1.6 * radius``).
    noise : float, metres
        Standard deviation of Gaussian noise added to every coordinate.
    seed : int
        Seed of the noise generator.

    Returns
    -------
    x, y, z, r : (n,) float ndarrays, metres
    """
    right_deg = left_deg if right_deg is None else right_deg
    spacing = 1.6 * radius if spacing is None else spacing
    xs, ys, zs = [], [], []
    golden = math.pi * (3.0 - math.sqrt(5.0))
    for sign, angle in ((-1.0, left_deg), (1.0, right_deg)):
        tan_a = math.tan(math.radians(angle))
        base_r = height / tan_a
        # half of the lateral surface (area pi R^2 / cos(alpha) / 2), one centre per spacing^2
        n = max(int(math.pi * base_r**2 / math.cos(math.radians(angle)) / 2 / spacing**2), 8)
        k = np.arange(n) + 0.5
        rho = base_r * np.sqrt(k / n)
        phi = (k * golden) % math.pi - math.pi / 2  # half plane: x has the sign `sign`
        xs.append(sign * rho * np.cos(phi))
        ys.append(rho * np.sin(phi))
        zs.append(radius + tan_a * (base_r - rho))
    x, y, z = (np.concatenate(a) for a in (xs, ys, zs))
    if noise > 0:
        rng = np.random.default_rng(seed)
        x, y, z = (a + rng.normal(0.0, noise, a.size) for a in (x, y, z))
    return x, y, z, np.full(x.size, float(radius))
