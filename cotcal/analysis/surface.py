"""Surface-exposed fraction of residues, from a top view of the particle bed.

Every sphere is rasterised onto a horizontal grid of square pixels, keeping per
pixel the highest surface point ``z + sqrt(r**2 - d**2)`` (``d`` the horizontal
distance from the pixel centre to the sphere centre) and the particle it belongs to.
A target (residue) particle is *exposed* when at least ``visible_threshold`` of the
pixels of its own projected disc show it on top. The exposed fraction is the
mass-weighted share of exposed targets (the paper's Eq. 18):
``eta = sum(m_exposed) / sum(m_target)``.

The threshold matters more than the pixel size (notes, section 11: 25 % / 75 %
gave 1.00 / 0.70 on one state against 0.83-0.96 at 50 %), so it is part of the result.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cotcal.errors import ConfigError, MeasurementError

__all__ = ["ExposureResult", "exposed_fraction", "plot_top_view", "rasterise_top_view"]

#: Largest top-view grid accepted (pixels); beyond it, choose a coarser pixel.
MAX_PIXELS = 40_000_000
_CHUNK_PAIRS = 2_000_000  # (sphere, pixel) pairs processed at once: bounds the memory


@dataclass(frozen=True, eq=False)
class ExposureResult:
    """Exposure of target particles seen from above.

    Attributes
    ----------
    fraction_by_mass : float
        ``eta``: exposed target mass over total target mass, in [0, 1].
    target_index : (n_target,) int ndarray
        Indices of the target particles in the input arrays.
    exposed_mask : (n_target,) bool ndarray
        Whether each target is exposed (``visible_fraction >= visible_threshold``).
    visible_fraction : (n_target,) float ndarray
        Share of each target's own disc pixels where it is the top-most particle.
    top_view : (ny, nx) int ndarray
        Index (into the input arrays) of the top-most particle per pixel, -1 where no
        particle covers the pixel. Row ``j`` is ``y = extent[2] + (j + 0.5) * pixel``,
        column ``i`` is ``x = extent[0] + (i + 0.5) * pixel``.
    top_height : (ny, nx) float ndarray, metres
        Height of the top-most surface per pixel (NaN where empty).
    extent : (4,) float ndarray, metres
        ``(xmin, xmax, ymin, ymax)`` of the grid.
    pixel : float, metres
    visible_threshold : float
    n_target, n_exposed : int
    target_mass, exposed_mass : float, kg
    target_xyr : (n_target, 3) float ndarray, metres
        ``x, y, radius`` of the targets (for the plot).
    warnings : list of str
    """

    fraction_by_mass: float
    target_index: np.ndarray
    exposed_mask: np.ndarray
    visible_fraction: np.ndarray
    top_view: np.ndarray
    top_height: np.ndarray
    extent: np.ndarray
    pixel: float
    visible_threshold: float
    n_target: int
    n_exposed: int
    target_mass: float
    exposed_mass: float
    target_xyr: np.ndarray
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready summary (no images)."""
        return {
            "fraction": self.fraction_by_mass,
            "n_target": self.n_target,
            "n_exposed": self.n_exposed,
            "target_mass": self.target_mass,
            "exposed_mass": self.exposed_mass,
            "pixel": self.pixel,
            "visible_threshold": self.visible_threshold,
            "warnings": list(self.warnings),
        }


def rasterise_top_view(x, y, z, radius, *, pixel: float, extent=None):
    """Top-most particle and surface height per pixel of a horizontal grid.

    Parameters
    ----------
    x, y, z : (n,) float ndarray, metres
        Sphere centres (z up).
    radius : (n,) float ndarray, metres
    pixel : float, metres
        Pixel edge length.
    extent : (xmin, xmax, ymin, ymax), optional, metres
        Grid bounds; default: the bounding box of the spheres' discs.

    Returns
    -------
    label : (ny, nx) int ndarray
        Index of the top-most sphere per pixel, -1 where empty.
    height : (ny, nx) float ndarray
        Its surface height there (NaN where empty).
    disc_pixels : (n,) int ndarray
        Number of pixels whose centre lies in each sphere's disc (at least 1: a sphere
        smaller than a pixel still owns the pixel holding its centre).
    extent : (4,) float ndarray
    """
    if extent is None:
        extent = (
            float(np.min(x - radius)),
            float(np.max(x + radius)),
            float(np.min(y - radius)),
            float(np.max(y + radius)),
        )
    x0, x1, y0, y1 = (float(v) for v in extent)
    nx = max(int(math.ceil((x1 - x0) / pixel)), 1)
    ny = max(int(math.ceil((y1 - y0) / pixel)), 1)
    if nx * ny > MAX_PIXELS:
        raise ConfigError(
            f"top view of {nx} x {ny} pixels is too large (pixel {pixel:g} m over "
            f"{x1 - x0:.3g} x {y1 - y0:.3g} m); use a larger pixel"
        )
    n = x.size
    # pixel index range covered by each disc (pixel centres within the bounding square)
    i0 = np.clip(np.ceil((x - radius - x0) / pixel - 0.5), 0, nx - 1).astype(np.int64)
    i1 = np.clip(np.floor((x + radius - x0) / pixel - 0.5), -1, nx - 1).astype(np.int64)
    j0 = np.clip(np.ceil((y - radius - y0) / pixel - 0.5), 0, ny - 1).astype(np.int64)
    j1 = np.clip(np.floor((y + radius - y0) / pixel - 0.5), -1, ny - 1).astype(np.int64)
    wx = np.maximum(i1 - i0 + 1, 0)
    wy = np.maximum(j1 - j0 + 1, 0)
    pairs = wx * wy

    best_h = np.full(nx * ny, -np.inf)
    best_id = np.full(nx * ny, -1, dtype=np.int64)
    disc_pixels = np.zeros(n, dtype=np.int64)

    def merge(pix, h, owner):
        # highest candidate per pixel within this batch, then against the running best
        order = np.lexsort((h, pix))
        pix, h, owner = pix[order], h[order], owner[order]
        last = np.empty(pix.size, dtype=bool)
        last[:-1] = pix[1:] != pix[:-1]
        last[-1] = True
        pix, h, owner = pix[last], h[last], owner[last]
        better = h > best_h[pix]
        best_h[pix[better]] = h[better]
        best_id[pix[better]] = owner[better]

    # batches of spheres with a bounded number of (sphere, pixel) pairs
    bounds = np.searchsorted(np.cumsum(pairs), np.arange(_CHUNK_PAIRS, pairs.sum(), _CHUNK_PAIRS))
    for batch in np.split(np.arange(n), np.unique(bounds)):
        if batch.size == 0:
            continue
        cnt = pairs[batch]
        owner = np.repeat(batch, cnt)
        if owner.size == 0:
            continue
        k = np.arange(owner.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ii = i0[owner] + k % wx[owner]
        jj = j0[owner] + k // wx[owner]
        dx = x0 + (ii + 0.5) * pixel - x[owner]
        dy = y0 + (jj + 0.5) * pixel - y[owner]
        d2 = radius[owner] ** 2 - dx * dx - dy * dy
        inside = d2 >= 0
        owner, ii, jj, d2 = owner[inside], ii[inside], jj[inside], d2[inside]
        disc_pixels += np.bincount(owner, minlength=n)
        merge(jj * nx + ii, z[owner] + np.sqrt(d2), owner)

    tiny = np.flatnonzero(disc_pixels == 0)
    if tiny.size:
        ii = np.clip(np.floor((x[tiny] - x0) / pixel), 0, nx - 1).astype(np.int64)
        jj = np.clip(np.floor((y[tiny] - y0) / pixel), 0, ny - 1).astype(np.int64)
        disc_pixels[tiny] = 1
        merge(jj * nx + ii, z[tiny] + radius[tiny], tiny)

    height = best_h.reshape(ny, nx)
    height[~np.isfinite(height)] = np.nan
    return best_id.reshape(ny, nx), height, disc_pixels, np.array([x0, x1, y0, y1])


def exposed_fraction(
    x,
    y,
    z,
    radius,
    is_target,
    mass,
    *,
    pixel: float = 0.0025,
    visible_threshold: float = 0.5,
) -> ExposureResult:
    """Mass fraction of target particles visible from above.

    Parameters
    ----------
    x, y, z : (n,) array_like of float, metres
        Centres of every particle of the bed (targets and others; z up).
    radius : (n,) array_like of float, metres, or scalar
    is_target : (n,) array_like of bool
        True for the particles whose exposure is measured (residues).
    mass : (n,) array_like of float, kg, or scalar
        Particle masses (only the targets' are used).
    pixel : float, metres
        Edge of a top-view pixel (default 2.5 mm, notes section 11).
    visible_threshold : float
        A target is exposed when at least this share of its disc pixels show it on top;
        0 < threshold <= 1.

    Returns
    -------
    ExposureResult

    Raises
    ------
    MeasurementError
        No target particles, or zero total target mass.
    ConfigError
        Bad pixel, threshold or array shapes.

    Examples
    --------
    A residue (r = 15 mm) half covered by a stalk sphere lying on it:

    >>> res = exposed_fraction([0.0, 0.0], [0.0, 0.015], [0.015, 0.03], [0.015, 0.015],
    ...                        [True, False], [0.001, 0.002])
    >>> res.n_target, round(float(res.visible_fraction[0]), 2), res.fraction_by_mass
    (1, 0.61, 1.0)
    """
    x, y, z = (np.asarray(a, dtype=float).ravel() for a in (x, y, z))
    n = x.size
    r = np.broadcast_to(np.asarray(radius, dtype=float), (n,)).copy() if n else x
    target = np.broadcast_to(np.asarray(is_target, dtype=bool), (n,)) if n else x.astype(bool)
    m = np.broadcast_to(np.asarray(mass, dtype=float), (n,)) if n else x
    if not (x.shape == y.shape == z.shape):
        raise ConfigError(f"x, y, z must have the same length, got {x.size}, {y.size}, {z.size}")
    if not (pixel > 0 and math.isfinite(pixel)):
        raise ConfigError(f"pixel must be a positive length in metres, got {pixel!r}")
    if not (0 < visible_threshold <= 1):
        raise ConfigError(f"visible_threshold must be in (0, 1], got {visible_threshold!r}")
    warnings: list[str] = []
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & np.isfinite(r) & (r > 0)
    if not ok.all():
        warnings.append(
            f"{int((~ok).sum())} particles with non-finite position or radius <= 0 left out "
            f"({int((~ok & target).sum())} of them targets)"
        )
    target_index = np.flatnonzero(target & ok)
    if target_index.size == 0:
        raise MeasurementError(
            f"exposed fraction undefined: none of the {n} particles is a target (residue)"
        )
    total_mass = float(m[target_index].sum())
    if not total_mass > 0:
        raise MeasurementError(
            f"exposed fraction undefined: total target mass is {total_mass!r} kg"
        )
    keep = np.flatnonzero(ok)
    label_k, height, disc_k, extent = rasterise_top_view(
        x[keep], y[keep], z[keep], r[keep], pixel=pixel
    )
    label = np.where(label_k >= 0, keep[np.maximum(label_k, 0)], -1)
    visible_px = np.bincount(label[label >= 0], minlength=n)
    disc = np.zeros(n, dtype=np.int64)
    disc[keep] = disc_k
    visible = visible_px[target_index] / disc[target_index]
    exposed = visible >= visible_threshold
    small = r[target_index] < 2 * pixel
    if small.any():
        warnings.append(
            f"{int(small.sum())} targets have a radius under 2 pixels ({pixel:g} m): their "
            "visible share is coarse; use a smaller pixel"
        )
    exposed_mass = float(m[target_index][exposed].sum())
    return ExposureResult(
        fraction_by_mass=exposed_mass / total_mass,
        target_index=target_index,
        exposed_mask=exposed,
        visible_fraction=visible,
        top_view=label,
        top_height=height,
        extent=extent,
        pixel=float(pixel),
        visible_threshold=float(visible_threshold),
        n_target=int(target_index.size),
        n_exposed=int(exposed.sum()),
        target_mass=total_mass,
        exposed_mass=exposed_mass,
        target_xyr=np.column_stack([x[target_index], y[target_index], r[target_index]]),
        warnings=warnings,
    )


def plot_top_view(
    result: ExposureResult, path: str | os.PathLike, *, title: str | None = None
) -> Path:
    """Write a PNG of the top view with exposed residues in green and buried ones in red.

    Non-target particles are shaded by surface height; each target's pixels where it is
    on top are coloured (green if exposed, red if buried) and its disc is outlined
    (solid if exposed, dashed if buried).

    Parameters
    ----------
    result : ExposureResult
    path : path-like
        Output PNG.
    title : str, optional

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    height = result.top_height
    finite = np.isfinite(height)
    lo = float(np.nanmin(height)) if finite.any() else 0.0
    hi = float(np.nanmax(height)) if finite.any() else 1.0
    shade = np.where(finite, (height - lo) / (hi - lo if hi > lo else 1.0), np.nan)
    rgb = np.ones(height.shape + (3,))
    grey = 0.35 + 0.5 * np.nan_to_num(shade, nan=1.0)
    rgb[finite] = grey[finite, None]
    exposed_ids = result.target_index[result.exposed_mask]
    buried_ids = result.target_index[~result.exposed_mask]
    rgb[np.isin(result.top_view, exposed_ids)] = (0.2, 0.7, 0.2)
    rgb[np.isin(result.top_view, buried_ids)] = (0.85, 0.2, 0.2)

    x0, x1, y0, y1 = result.extent
    aspect = (y1 - y0) / (x1 - x0) if x1 > x0 else 1.0
    fig, ax = plt.subplots(figsize=(7.0, max(2.5, min(12.0, 7.0 * aspect))))
    ax.imshow(
        rgb,
        origin="lower",
        extent=(x0, x0 + rgb.shape[1] * result.pixel, y0, y0 + rgb.shape[0] * result.pixel),
        interpolation="nearest",
    )
    for (cx, cy, cr), exposed in zip(result.target_xyr, result.exposed_mask, strict=True):
        ax.add_patch(
            Circle(
                (cx, cy),
                cr,
                fill=False,
                lw=0.8,
                ec="darkgreen" if exposed else "darkred",
                ls="-" if exposed else "--",
            )
        )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        title
        or (
            f"exposed {result.n_exposed}/{result.n_target} residues, eta = "
            f"{result.fraction_by_mass:.3f} (visible >= {result.visible_threshold:g}, "
            f"pixel {result.pixel * 1000:g} mm)"
        ),
        fontsize=9,
    )
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
