"""Contacts and clusters of spheres: touching pairs, the deepest overlap, the largest touching group.

Pure functions over particle arrays (metres). Used by the repose measurement and by the heap-angle
extractor of case-defined tests (:mod:`cotcal.analysis.extractors`).
"""

from __future__ import annotations

import numpy as np


def _pairs(x, y, z, r, slack: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sphere pairs closer than ``r_i + r_j + slack · min(r_i, r_j)``: (i, j, gap), gap < 0 = overlap.

    A KD-tree keeps memory linear in the number of spheres.
    """
    from scipy.spatial import cKDTree

    pos = np.column_stack([x, y, z])
    if len(pos) < 2:
        empty = np.zeros(0, dtype=int)
        return empty, empty, np.zeros(0)
    reach = 2.0 * float(np.max(r)) * (1.0 + slack)
    pairs = cKDTree(pos).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        empty = np.zeros(0, dtype=int)
        return empty, empty, np.zeros(0)
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(pos[i] - pos[j], axis=1) - r[i] - r[j]
    keep = gap < slack * np.minimum(r[i], r[j])
    return i[keep], j[keep], gap[keep]


def max_pair_overlap(x, y, z, r) -> tuple[float, float]:
    """Deepest sphere–sphere contact: (max δ/(r_i + r_j), max δ/min(r_i, r_j)); 0 if none.

    δ/(r_i + r_j) is the per-sphere deformation δ/(2R) of notes section 10 for equal spheres, the
    quantity ``max_overlap_ratio`` / ``soft_overlap_ratio`` bound.
    """
    r = np.asarray(r, float)
    i, j, gap = _pairs(x, y, z, r)
    if gap.size == 0:
        return 0.0, 0.0
    depth = -gap
    relative = depth / (r[i] + r[j])
    of_smaller = depth / np.minimum(r[i], r[j])
    return float(max(relative.max(), 0.0)), float(max(of_smaller.max(), 0.0))


def heap_cluster(x, y, z, r, tolerance: float = 0.1) -> np.ndarray:
    """Mask of the heap: the connected group of touching spheres with the largest volume.

    Two spheres touch when their gap is below ``tolerance`` times the smaller radius. Strays
    (spheres that rolled or bounced away) are not part of the pile the paper photographs.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    r = np.asarray(r, float)
    n = len(r)
    if n == 0:
        return np.zeros(0, dtype=bool)
    i, j, _ = _pairs(x, y, z, r, slack=tolerance)
    graph = coo_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    volume = np.bincount(label, weights=r**3)
    return label == int(np.argmax(volume))
