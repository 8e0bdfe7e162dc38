"""Flank line fits of a heap silhouette: split at the apex, least-squares lines through the flank band,
per-view results combined.

For particle silhouettes each flank line is the tangent to the outermost particle tops: a first fit
through the boundary with its narrow dips bridged (:func:`bridge_dips`) finds the flank, then the
line is fitted to the upper convex hull of the boundary from the apex down to where the toe rises
above that flank (:func:`flank_hull`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cotcal.errors import ConfigError, MeasurementError

#: A flank with fewer boundary points than this cannot be fitted.
MIN_FLANK_POINTS = 5


@dataclass(frozen=True, eq=False)
class ViewProfile:
    """Boundary profile of one view, kept for the audit plot.

    Lengths are in the input unit (metres for particles, pixels for photos). Heights
    ``top`` are absolute (same origin as ``z``), not relative to the base.

    Attributes
    ----------
    azimuth_deg : float or None
        Viewing azimuth (None for a photo).
    u : (n_columns,) float ndarray
        Horizontal coordinate of each boundary column.
    top : (n_columns,) float ndarray
        Upper boundary height per column; NaN where the column is outside the heap.
    apex_u, apex_top : float
        Position and height of the apex column.
    base : float
        Base height.
    band : (2,) float ndarray
        Absolute heights ``base + flank * apex_height`` bounding the fitted flank.
    left_mask, right_mask : (n_columns,) bool ndarray
        Columns used in the left / right line fits.
    left_fit, right_fit : (2,) float ndarray or None
        ``(slope, intercept)`` of ``top = slope * u + intercept``; None if that side
        had too few points.
    fitted : (n_columns,) float ndarray or None
        Heights the lines were fitted to: on each flank the anchored upper convex hull of
        ``top`` (:func:`flank_hull`), elsewhere ``top`` with its dips bridged
        (:func:`bridge_dips`); None when ``top`` itself was fitted (a photo).
    discs : (n, 3) float ndarray or None
        ``(u, z, r)`` of the projected particles (None for a photo).
    image : 2-D bool ndarray or None
        Heap mask of a photo (rows top to bottom), None for particles.
    photo : 2-D float ndarray or None
        Grayscale photo the mask was taken from (None for particles).
    """

    azimuth_deg: float | None
    u: np.ndarray
    top: np.ndarray
    apex_u: float
    apex_top: float
    base: float
    band: np.ndarray
    left_mask: np.ndarray
    right_mask: np.ndarray
    left_fit: np.ndarray | None
    right_fit: np.ndarray | None
    fitted: np.ndarray | None = None
    discs: np.ndarray | None = None
    image: np.ndarray | None = None
    photo: np.ndarray | None = None


def check_flank(flank) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in flank)
    except (TypeError, ValueError):
        raise ConfigError(f"flank must be two fractions (lo, hi), got {flank!r}") from None
    if not (0.0 <= lo < hi <= 1.0):
        raise ConfigError(
            f"flank must satisfy 0 <= lo < hi <= 1 (fractions of the apex height), got {flank!r}"
        )
    return lo, hi


def fit_side(u: np.ndarray, top: np.ndarray, mask: np.ndarray):
    """Least-squares line through the masked boundary points: (slope, intercept), rms."""
    uu, hh = u[mask], top[mask]
    n = uu.size
    if n < MIN_FLANK_POINTS:
        return None, math.nan
    # closed-form least squares (np.polyfit's lstsq costs 30 µs a call, this 5)
    mu, mh = float(uu.sum()) / n, float(hh.sum()) / n
    du_, dh_ = uu - mu, hh - mh
    sxx = float(du_ @ du_)
    if sxx == 0:
        return None, math.nan
    slope = float(du_ @ dh_) / sxx
    resid = dh_ - slope * du_
    rms = math.sqrt(float(resid @ resid) / n)
    return np.array([slope, mh - slope * mu]), rms


def fit_flank(u, top, in_band, side, band, iterations: int = 5):
    """Fit one flank; the band is applied to ``u`` (the regressor), not to the heights.

    Selecting boundary points by their height truncates the scatter of the dependent
    variable and biases the slope towards zero (by about 0.2 deg on a rough heap). So
    the first fit uses the points inside the height band; then the band edges are
    mapped to horizontal positions through the fitted line and every boundary column
    between them is used, until the selection stops changing.
    """
    mask = in_band
    fit, rms = fit_side(u, top, mask)
    for _ in range(iterations):
        if fit is None or fit[0] == 0:
            break
        u_edges = (band - fit[1]) / fit[0]
        lo_edge, hi_edge = (u_edges[0], u_edges[1]) if u_edges[0] <= u_edges[1] else (u_edges[1], u_edges[0])
        new_mask = side & (u >= lo_edge) & (u <= hi_edge)
        if not (new_mask ^ mask).any():  # np.array_equal, without its checks
            break
        new_fit, new_rms = fit_side(u, top, new_mask)
        if new_fit is None:
            break
        mask, fit, rms = new_mask, new_fit, new_rms
    return mask, fit, rms


def upper_hull(u: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Indices of the upper convex hull of points sorted by ``u`` (monotone chain).

    A few vectorised rounds first drop every point that is not above the chord between its
    neighbours (it cannot be a hull vertex); the exact chain then runs on what is left, about a
    tenth of a silhouette's columns.
    """
    keep = None
    if u.size > 64:  # below that the chain alone is faster
        keep = np.arange(u.size)
        for _ in range(3):
            a, b, c = keep[:-2], keep[1:-1], keep[2:]
            above = (u[b] - u[a]) * (h[c] - h[a]) - (h[b] - h[a]) * (u[c] - u[a]) < 0
            if above.all() or keep.size < 64:
                break
            mask = np.ones(keep.size, dtype=bool)
            mask[1:-1] = above
            keep = keep[mask]
        u, h = u[keep], h[keep]
    uu, hh = u.tolist(), h.tolist()  # Python floats: 3× faster than numpy scalars
    hull: list[int] = []
    for i in range(len(uu)):
        ui, hi = uu[i], hh[i]
        while len(hull) >= 2:
            a_, b_ = hull[-2], hull[-1]
            # b_ is not above the chord a_ -> i: drop it
            if (uu[b_] - uu[a_]) * (hi - hh[a_]) - (hh[b_] - hh[a_]) * (ui - uu[a_]) >= 0:
                hull.pop()
            else:
                break
        hull.append(i)
    out = np.asarray(hull, dtype=np.int64)
    return out if keep is None else keep[out]


def bridge_dips(u: np.ndarray, top: np.ndarray, length: float) -> np.ndarray:
    """Silhouette boundary with its dips bridged: the local upper convex hull.

    A straight edge of length ``length`` laid on the boundary from above: the boundary
    is cut into windows of ``length`` overlapping by half, the upper convex hull of
    each window is taken, and each column gets the highest hull over it. Every dip
    narrower than ``length / 2`` is replaced by the chord over it (dips up to
    ``length`` are partly bridged); the crests, and any feature wider than ``length``
    (a curved or stepped flank), are kept. Never lower than ``top``, never above its
    maximum.

    Parameters
    ----------
    u : (n_columns,) float ndarray
        Column positions, increasing (any unit).
    top : (n_columns,) float ndarray
        Boundary heights (same unit); NaN columns are left NaN and split the boundary
        into runs that are bridged separately.
    length : float
        Longest bridge (same unit as ``u``), e.g. a few particle diameters.

    Returns
    -------
    (n_columns,) float ndarray
    """
    u = np.asarray(u, dtype=float)
    top = np.asarray(top, dtype=float)
    out = top.copy()
    finite = np.isfinite(top)
    if not finite.any():
        return out
    # runs of finite columns
    edges = np.flatnonzero(np.diff(np.r_[False, finite, False].astype(np.int8)))
    for j0, j1 in zip(edges[::2], edges[1::2], strict=True):
        uu, hh = u[j0:j1], top[j0:j1]
        best = hh.copy()
        starts = np.arange(uu[0], uu[-1], length / 2.0) if uu[-1] > uu[0] else uu[:1]
        for s in starts:
            k0, k1 = np.searchsorted(uu, [s, s + length], side="left")
            if k1 - k0 < 3:
                continue
            hv = k0 + upper_hull(uu[k0:k1], hh[k0:k1])
            np.maximum(best[k0:k1], np.interp(uu[k0:k1], uu[hv], hh[hv]), out=best[k0:k1])
        out[j0:j1] = best
    return out


def flank_hull(u: np.ndarray, top: np.ndarray, mask: np.ndarray, fit: np.ndarray, apex: int,
               end: int) -> tuple[np.ndarray, slice]:
    """One flank's boundary replaced by its upper convex hull, from the apex to the toe's anchor.

    The line a flank's outermost particle tops touch is a supporting line of the silhouette,
    and the upper convex hull is the envelope of all of them. Over the flank band alone the hull
    droops at the band's ends, which rarely fall on a particle top; anchored on the whole flank it
    is straight where the flank is. Two ends anchor it:

    - the apex side: everything up to the apex column (the rounded or truncated apex lies below
      the flank's line, so it holds the hull up without tilting it);
    - the toe side: every column from the flanks' band outwards as long as the boundary stays at or
      below the band's tangent line (the line ``fit``, the flank's first estimate, raised to touch
      the highest boundary point of the ``mask`` columns). The first column above it marks where
      the flank ends: a skirt of particles spread on the base or a concave toe rises above the
      flank's line there, and a hull anchored on it would tilt the whole flank towards the base.

    Parameters
    ----------
    u, top : (n_columns,) float ndarray
        Column positions (increasing) and boundary heights, finite from the apex to ``end``.
    mask : (n_columns,) bool ndarray
        Columns of the first fit (the flank band), all on the same side of ``apex``.
    fit : (2,) float ndarray
        ``(slope, intercept)`` of the first fit.
    apex, end : int
        Column of the apex and the outermost column of the flank (its toe end).

    Returns
    -------
    hull : (n_columns,) float ndarray
        The hull over the anchored columns, NaN elsewhere.
    anchored : slice
        The anchored columns.
    """
    cols = np.flatnonzero(mask)
    line = fit[0] * u + fit[1]
    # raised to the band's outermost top; a hundredth of a column of slack, so that tops which
    # touch the line between two columns (sampled a little above it) stay in
    slack = 0.01 * float(u[1] - u[0]) if u.size > 1 else 0.0
    line = line + float(np.max(top[cols] - line[cols])) + slack
    if end < apex:  # left flank: the toe is at low column numbers
        above = np.flatnonzero(top[end : cols[0]] > line[end : cols[0]])
        anchored = slice(end + above[-1] + 1 if above.size else end, apex + 1)
    else:
        above = np.flatnonzero(top[cols[-1] + 1 : end + 1] > line[cols[-1] + 1 : end + 1])
        anchored = slice(apex, cols[-1] + above[0] + 1 if above.size else end + 1)
    uu, hh = u[anchored], top[anchored]
    vertices = upper_hull(uu, hh)
    hull = np.full(top.size, np.nan)
    hull[anchored] = np.interp(uu, uu[vertices], hh[vertices])
    return hull, anchored


def split_and_fit(u, top, base, lo, hi, label, warnings, bridge: float | None = None):
    """Apex split + flank fits on one boundary profile.

    ``top`` is NaN outside the heap. With ``bridge`` (a length in the unit of ``u``; particle
    silhouettes, whose upper boundary is exact: nothing of the heap lies above the line its
    outermost particles touch) each flank is found by a fit through :func:`bridge_dips` of the
    boundary, then fitted again through its anchored upper convex hull (:func:`flank_hull`):
    the tangent to the outermost tops. Without it (a photo) the raw boundary is fitted. Returns
    a dict of the per-view numbers plus the pieces of a :class:`ViewProfile`.
    """
    inside = np.isfinite(top)
    apex = int(np.argmax(np.where(inside, top, -np.inf)))  # np.nanargmax, without its copies
    # Keep the run of covered columns around the apex (drop stray particles).
    gaps = np.flatnonzero(~inside)
    left_gaps = gaps[gaps < apex]
    right_gaps = gaps[gaps > apex]
    j0 = left_gaps[-1] + 1 if left_gaps.size else 0
    j1 = right_gaps[0] - 1 if right_gaps.size else top.size - 1
    heap = np.zeros(top.size, dtype=bool)
    heap[j0 : j1 + 1] = True
    apex_top = float(top[apex])
    height = apex_top - base
    band = np.array([base + lo * height, base + hi * height])
    fitted = None
    if bridge is not None:
        fitted = bridge_dips(u, np.where(heap, top, np.nan), bridge)
    idx = np.arange(top.size)

    lo_band, hi_band = float(band[0]), float(band[1])

    def fit_side(heights, side):
        in_band = heap & (heights >= lo_band) & (heights <= hi_band)  # False at NaN, no warning
        return fit_flank(u, heights, in_band & side, heap & side, band)

    fits = {}
    for name, side, end in (("left", idx < apex, j0), ("right", idx > apex, j1)):
        fits[name] = fit_side(top if fitted is None else fitted, side)
        if fitted is not None and fits[name][1] is None:
            # no flank once bridged (a single layer of particles): keep the outlines' fit
            raw = fit_side(top, side)
            if raw[1] is not None:
                fits[name] = raw
                fitted[side] = top[side]
                warnings.append(
                    f"{label}: {name} flank has no slope once the dips between particles are "
                    "bridged; fitted the raw particle outlines"
                )
        elif fitted is not None:
            # the flank found: fit the tangent to its outermost tops (the anchored hull)
            hull, anchored = flank_hull(u, top, fits[name][0], fits[name][1], apex, end)
            tangent = fit_side(hull, side & np.isfinite(hull))
            if tangent[1] is not None:
                fits[name] = tangent
                fitted[anchored] = hull[anchored]
    (left_mask, left_fit, left_rms), (right_mask, right_fit, right_rms) = fits["left"], fits["right"]
    sides = {}
    for side, fit, mask in (("left", left_fit, left_mask), ("right", right_fit, right_mask)):
        if fit is None:
            warnings.append(
                f"{label}: {side} flank has {int(mask.sum())} boundary points between "
                f"{lo:.0%} and {hi:.0%} of the apex height (need >= {MIN_FLANK_POINTS}); "
                "side left out"
            )
            sides[side] = math.nan
        else:
            slope = fit[0] if side == "left" else -fit[0]
            sides[side] = math.degrees(math.atan(slope))
            if slope <= 0:
                warnings.append(
                    f"{label}: {side} flank slopes the wrong way ({sides[side]:.1f} deg): "
                    "is the heap one particle tall or hollow?"
                )
    numbers = {
        "left_deg": sides["left"],
        "right_deg": sides["right"],
        "n_left": int(left_mask.sum()),
        "n_right": int(right_mask.sum()),
        "left_rms": left_rms,
        "right_rms": right_rms,
    }
    top_heap = np.where(heap, top, np.nan)
    pieces = {
        "u": u,
        "top": top_heap,
        "apex_u": float(u[apex]),
        "apex_top": apex_top,
        "base": float(base),
        "band": band,
        "left_mask": left_mask,
        "right_mask": right_mask,
        "left_fit": left_fit,
        "right_fit": right_fit,
        "fitted": fitted,
    }
    return numbers, pieces


def combine(per_view: list[dict], what: str, hint: str = "") -> tuple[float, float, float]:
    left = np.array([v["left_deg"] for v in per_view], dtype=float)
    right = np.array([v["right_deg"] for v in per_view], dtype=float)
    both = np.concatenate([left, right])
    if not np.isfinite(both).any():
        counts = ", ".join(
            ("image" if v.get("azimuth_deg") is None else f"{v['azimuth_deg']:g} deg")
            + f": {v['n_left']}/{v['n_right']}"
            for v in per_view
        )
        raise MeasurementError(
            f"angle of repose undefined: no flank of {what} has >= {MIN_FLANK_POINTS} boundary "
            f"points in the fitted height band (left/right points per view: {counts}){hint}"
        )

    def mean(a):
        a = a[np.isfinite(a)]
        return float(a.mean()) if a.size else math.nan

    return mean(both), mean(left), mean(right)
