"""The silhouette of a heap in one view: the exact upper boundary of the union of particle discs,
column by column on a grid finer than the smallest particle.
"""

from __future__ import annotations

import math

import numpy as np


def upper_envelope(u: np.ndarray, z: np.ndarray, r: np.ndarray, du: float):
    """Exact upper boundary of a union of discs, sampled on columns of width ``du``.

    Parameters
    ----------
    u, z, r : (n,) float ndarray
        Disc centres and radii in the image plane.
    du : float
        Column spacing (same unit).

    Returns
    -------
    grid : (n_columns,) float ndarray
        Column centres.
    top : (n_columns,) float ndarray
        ``max_i z_i + sqrt(r_i**2 - (grid - u_i)**2)`` over the discs covering the
        column; NaN for columns no disc covers.
    """
    lo = float(np.min(u - r))
    n_col = int(math.ceil((float(np.max(u + r)) - lo) / du)) + 1
    grid = lo + (np.arange(n_col) + 0.5) * du
    j0 = np.ceil((u - r - lo) / du - 0.5).astype(np.int64)
    j1 = np.floor((u + r - lo) / du - 0.5).astype(np.int64)
    j0 = np.clip(j0, 0, n_col - 1)
    j1 = np.clip(j1, -1, n_col - 1)
    counts = np.maximum(j1 - j0 + 1, 0)
    # a disc narrower than a column still marks the column holding its centre
    tiny = counts == 0
    if tiny.any():
        centre_col = np.clip(np.floor((u - lo) / du).astype(np.int64), 0, n_col - 1)
        j0 = np.where(tiny, centre_col, j0)
        counts = np.where(tiny, 1, counts)
    owner = np.repeat(np.arange(u.size), counts)
    starts = np.cumsum(counts) - counts
    cols = j0[owner] + (np.arange(owner.size) - starts[owner])
    d = grid[cols] - u[owner]
    h = z[owner] + np.sqrt(np.maximum(r[owner] ** 2 - d**2, 0.0))
    top = np.full(n_col, -np.inf)
    np.maximum.at(top, cols, h)
    top[~np.isfinite(top)] = np.nan
    return grid, top


def upper_envelopes(u: np.ndarray, z: np.ndarray, r: np.ndarray, du: float):
    """:func:`upper_envelope` of the same discs in several views at once: the same arrays.

    ``u`` is ``(n_views, n)``: row ``k`` the discs' image coordinate in view ``k`` (``z`` and
    ``r`` are shared). One pass over all views instead of one per view (~25 numpy calls each);
    the arithmetic per element is that of :func:`upper_envelope`, and the maximum per column
    does not depend on order, so every ``(grid, top)`` is bit for bit the one view's.

    Returns
    -------
    list of (grid, top)
        One pair per view, as :func:`upper_envelope` returns it.
    """
    n_views, n = u.shape
    lo = np.min(u - r, axis=1)
    n_col = np.ceil((np.max(u + r, axis=1) - lo) / du).astype(np.int64) + 1
    offset = np.cumsum(n_col) - n_col
    local = np.arange(int(n_col.sum())) - np.repeat(offset, n_col)
    grid = np.repeat(lo, n_col) + (local + 0.5) * du
    lo_ = lo[:, None]
    j0 = np.ceil((u - r - lo_) / du - 0.5).astype(np.int64)
    j1 = np.floor((u + r - lo_) / du - 0.5).astype(np.int64)
    last = (n_col - 1)[:, None]
    j0 = np.clip(j0, 0, last)
    j1 = np.clip(j1, -1, last)
    counts = np.maximum(j1 - j0 + 1, 0)
    tiny = counts == 0
    if tiny.any():
        centre_col = np.clip(np.floor((u - lo_) / du).astype(np.int64), 0, last)
        j0 = np.where(tiny, centre_col, j0)
        counts = np.where(tiny, 1, counts)
    j0 = (j0 + offset[:, None]).ravel()  # columns of all views in one row
    counts = counts.ravel()
    owner = np.repeat(np.arange(n_views * n), counts)
    starts = np.cumsum(counts) - counts
    cols = j0[owner] + (np.arange(owner.size) - starts[owner])
    disc = owner % n
    d = grid[cols] - u.ravel()[owner]
    h = z[disc] + np.sqrt(np.maximum(r[disc] ** 2 - d**2, 0.0))
    top = np.full(grid.size, -np.inf)
    np.maximum.at(top, cols, h)
    top[~np.isfinite(top)] = np.nan
    return [(grid[o : o + c], top[o : o + c]) for o, c in zip(offset.tolist(), n_col.tolist(), strict=True)]
