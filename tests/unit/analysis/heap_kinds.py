"""Heaps of spheres whose angle of repose is known by construction, of three kinds (issue #22).

``filled``
    Random sequential addition (RSA) inside a cone, the surface layer first (every candidate
    touching the cone), then the interior: a dense outer layer (:func:`rsa_cone_heap`).
``sparse``
    Plain RSA inside a cone: uniform random candidates in the cone's volume, a sphere kept if it
    lies inside the cone and overlaps no kept sphere. Almost no sphere touches the cone, so the
    free surface is sparse (:func:`plain_rsa_cone_heap`).
``wall``
    A real LIGGGHTS packing poured into a fixed conical funnel (wall at the angle from the
    horizontal), settled, struck off and turned upside down: its outer surface is the spheres
    resting against the wall (:func:`cone_wall_heap`, from the dumps in ``tests/data/heaps/``).

In every kind the heap's angle is that of the cone the outer particle surfaces touch: no sphere
pokes through it. Polydisperse spheres, radius 2.5-3.5 mm (uniform; LIGGGHTS: five classes).
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import numpy as np

R_MIN, R_MAX = 0.0025, 0.0035  # sphere radii, m
KINDS = ("filled", "sparse", "wall")
ANGLES = (28.0, 36.5, 47.46, 55.0)
#: Seeds of the synthetic heaps in the tests; 100-104 were held out while the extractor was fixed.
SEEDS = (0, 1, 2)
DATA = Path(__file__).resolve().parents[2] / "data" / "heaps"
#: The LIGGGHTS heaps: ``dump.<version>.<deck>_<angle>deg.<date>.<nprocs>.gz``.
WALL_DUMP = re.compile(r"dump\.3\.8\.cone_wall_(?P<angle>\d+(?:p\d+)?)deg\.(?P<date>\d{8})\.1\.gz$")


class _CellPacker:
    """Non-overlapping spheres kept on a cell list of cubes of side ``2 * R_MAX`` (8 slots each).

    ``strict`` decides how candidates of one batch that overlap each other are resolved: True is
    true sequential addition (a candidate is rejected only by an earlier *kept* one); False rejects
    every candidate that overlaps any earlier candidate of its batch (the filled-surface generator,
    kept bit-for-bit).
    """

    def __init__(self, lo, extent, cap: int, *, strict: bool):
        self.cell = 2.0 * R_MAX
        self.lo = np.asarray(lo, float) - self.cell
        self.shape = np.ceil((np.asarray(extent, float) + 2 * self.cell) / self.cell).astype(int) + 1
        self.slots = 8  # centres >= 2 R_MIN apart: a cube of side 2 R_MAX holds at most 8
        self.grid = np.full((int(np.prod(self.shape)), self.slots), -1, dtype=np.int64)
        self.filled = np.zeros(self.grid.shape[0], dtype=np.int64)
        s1, s2 = int(self.shape[1]), int(self.shape[2])
        self.nbr = np.array([(i * s1 + j) * s2 + k for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
        self.cap = cap
        self.pts = np.full((cap + 1, 3), 1e9)  # last row: a far-away dummy for empty slots (-1)
        self.rad = np.zeros(cap + 1)
        self.n = 0
        self.strict = strict

    def add(self, c, rc):
        ijk = ((c - self.lo) // self.cell).astype(np.int64)
        cc = (ijk[:, 0] * self.shape[1] + ijk[:, 1]) * self.shape[2] + ijk[:, 2]
        used = max(int(self.filled.max()), 1)  # slots past the fullest cell are all empty
        ids = self.grid[cc[:, None] + self.nbr[None, :], :used].reshape(len(c), -1)
        d2 = ((c[:, None, :] - self.pts[ids]) ** 2).sum(-1)
        free = ~(d2 < (rc[:, None] + self.rad[ids]) ** 2).any(1)
        c, rc, cc = c[free], rc[free], cc[free]
        d2 = ((c[:, None] - c[None]) ** 2).sum(-1)
        clash = np.tril(d2 < (rc[:, None] + rc[None]) ** 2, -1)
        if self.strict:
            keep = np.ones(len(c), dtype=bool)
            for i in np.flatnonzero(clash.any(1)):
                keep[i] = not (clash[i] & keep).any()
        else:
            keep = ~clash.any(1)
        order = np.argsort(cc[keep], kind="stable")
        c, rc, cc = c[keep][order], rc[keep][order], cc[keep][order]
        slot = self.filled[cc] + np.arange(cc.size) - np.searchsorted(cc, cc)
        if self.n + cc.size > self.cap or (cc.size and slot.max() >= self.slots):
            raise RuntimeError("cell packer overflow")
        new = np.arange(self.n, self.n + cc.size)
        self.grid[cc, slot] = new
        np.add.at(self.filled, cc, 1)
        self.pts[new], self.rad[new] = c, rc
        self.n += cc.size

    def add_batches(self, c, rc, batch: int = 400):
        for s in range(0, len(c), batch):
            self.add(c[s : s + batch], rc[s : s + batch])

    def spheres(self):
        n = self.n
        return self.pts[:n, 0].copy(), self.pts[:n, 1].copy(), self.pts[:n, 2].copy(), self.rad[:n].copy()


def _cone(angle_deg: float, n_target: int, packing: float):
    """tan, sec of the slope and the base radius of a cone holding ``n_target`` spheres."""
    t = math.radians(angle_deg)
    tan_t, sec_t = math.tan(t), 1.0 / math.cos(t)
    v_mean = 4.0 / 3.0 * math.pi * (R_MAX**4 - R_MIN**4) / (4.0 * (R_MAX - R_MIN))  # E[r^3]
    base_r = (3.0 * n_target * v_mean / (packing * math.pi * tan_t)) ** (1.0 / 3.0)
    return tan_t, sec_t, base_r


def _ring(rng, rho, size):
    phi = rng.uniform(0.0, 2.0 * math.pi, size)
    return rho * np.cos(phi), rho * np.sin(phi)


def rsa_cone_heap(angle_deg, *, n_target=3000, seed=0, surface_attempts=10, fill_attempts=6):
    """Spheres packed by random sequential addition inside a cone of slope ``angle_deg``.

    The cone stands on ``z = 0``: its surface is ``z = (R - rho) * tan(angle)``, with the
    base radius ``R`` chosen for about ``n_target`` spheres. A sphere of radius ``r`` at
    ``(rho, z)`` is inside when ``z >= r`` and ``z + r / cos(angle) <= (R - rho) * tan(angle)``
    (its distance to the cone's generatrix is at least ``r``). First ``surface_attempts``
    rounds of candidates *touching* the cone (equality; roughly one candidate per sphere
    area of the surface per round) fill the surface layer to about 75 % of RSA jamming,
    like the dense outer layer of a settled heap; then ``fill_attempts`` rounds of
    candidates uniform in the volume fill the interior. A candidate is kept if it overlaps
    no kept sphere (cell list of cells ``2 * R_MAX``; within a batch, earlier candidates win).

    Parameters
    ----------
    angle_deg : float, degrees
        Slope of the cone's generatrix (the heap's angle of repose).
    n_target : int
        Approximate number of spheres (sets the base radius).
    seed : int
        Seed of the generator.
    surface_attempts, fill_attempts : int
        Rounds of surface and interior candidates.

    Returns
    -------
    x, y, z, r : (n,) float ndarrays, metres
    base_radius : float, metres
    """
    rng = np.random.default_rng(seed)
    tan_t, sec_t, base_r = _cone(angle_deg, n_target, 0.30)
    height = base_r * tan_t
    pack = _CellPacker([-base_r, -base_r, 0.0], [2 * base_r, 2 * base_r, height], 4 * n_target, strict=False)
    per_round = int(base_r**2 * sec_t / R_MAX**2)  # surface area / sphere cross-section
    for _ in range(surface_attempts):
        r = rng.uniform(R_MIN, R_MAX, per_round)
        rho = (base_r - r * (1.0 + sec_t) / tan_t) * np.sqrt(rng.uniform(0.0, 1.0, per_round))
        z = (base_r - rho) * tan_t - r * sec_t
        pack.add_batches(np.column_stack([*_ring(rng, rho, per_round), z]), r)
    per_round = int(3 * math.pi * base_r**2 * height / 3.0 / (2 * R_MAX) ** 3)
    for _ in range(fill_attempts):
        r = rng.uniform(R_MIN, R_MAX, per_round)
        rho = base_r * np.sqrt(rng.uniform(0.0, 1.0, per_round))
        z = rng.uniform(0.0, height, per_round)
        ok = (z >= r) & (z + r * sec_t <= (base_r - rho) * tan_t)
        pack.add_batches(np.column_stack([*_ring(rng, rho[ok], int(ok.sum())), z[ok]]), r[ok])
    return (*pack.spheres(), base_r)


def _rsa_round(kept_c, kept_r, c, rc):
    """One round of sequential addition: the candidates ``c, rc`` (in order) that are kept.

    A candidate is kept if it overlaps no sphere of ``kept_c, kept_r`` and no candidate kept
    before it in this round: exactly one-at-a-time random sequential addition.
    """
    from scipy.spatial import cKDTree

    reach = 2.0 * R_MAX
    free = np.ones(len(c), dtype=bool)
    if len(kept_c):
        tree = cKDTree(kept_c)
        nearest, _ = tree.query(c, k=1, distance_upper_bound=reach)
        free = nearest >= rc + R_MAX  # clear of every kept sphere, whatever its radius
        unsure = np.flatnonzero(~free & (nearest >= rc + R_MIN))  # the rest overlap for sure
        if unsure.size:
            pairs = cKDTree(c[unsure]).sparse_distance_matrix(tree, reach, output_type="ndarray")
            hit = np.zeros(unsure.size, dtype=bool)
            hit[pairs["i"][pairs["v"] < rc[unsure][pairs["i"]] + kept_r[pairs["j"]]]] = True
            free[unsure[~hit]] = True
    idx = np.flatnonzero(free)
    c, rc = c[idx], rc[idx]
    pairs = cKDTree(c).query_pairs(reach, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    clash = np.linalg.norm(c[i] - c[j], axis=1) < rc[i] + rc[j]
    i, j = i[clash], j[clash]
    later, earlier = np.maximum(i, j), np.minimum(i, j)
    order = np.lexsort((earlier, later))
    keep = [True] * len(c)
    for k, e in zip(later[order].tolist(), earlier[order].tolist(), strict=True):
        if keep[e]:  # an earlier rival was kept (candidates are visited in order): reject k
            keep[k] = False
    return idx[np.asarray(keep, dtype=bool)]


def plain_rsa_cone_heap(angle_deg, *, n_target=3000, seed=0, attempts=12):
    """Plain random sequential addition inside a cone of slope ``angle_deg`` (no surface pass).

    Candidates are uniform in the cone's volume (centre uniform in the cone standing on
    ``z = 0``, radius uniform in ``[R_MIN, R_MAX]``), in ``attempts`` rounds of about three
    candidates per cube of side ``2 * R_MAX``. A candidate of radius ``r`` at ``(rho, z)`` is kept
    if the whole sphere is inside the cone (``z >= r`` and its distance to the generatrix,
    ``((R - rho) * tan(angle) - z) * cos(angle)``, at least ``r``) and it overlaps no sphere kept
    before it (true one-at-a-time order, also within a round). Nothing is placed on the surface,
    so the spheres nearest the cone stand off it by a random gap: a sparse free surface.

    Returns
    -------
    x, y, z, r : (n,) float ndarrays, metres
    base_radius : float, metres
    """
    rng = np.random.default_rng(seed)
    tan_t, sec_t, base_r = _cone(angle_deg, n_target, 0.30)
    height = base_r * tan_t
    per_round = int(math.pi * base_r**2 * height / (2 * R_MAX) ** 3)  # 3 x cone volume / cube
    kept_c, kept_r = np.zeros((0, 3)), np.zeros(0)
    for _ in range(attempts):
        r = rng.uniform(R_MIN, R_MAX, per_round)
        z = height * (1.0 - rng.uniform(0.0, 1.0, per_round) ** (1.0 / 3.0))  # uniform in the cone
        rho = (base_r - z / tan_t) * np.sqrt(rng.uniform(0.0, 1.0, per_round))
        ok = (z >= r) & (z + r * sec_t <= (base_r - rho) * tan_t)
        c = np.column_stack([*_ring(rng, rho[ok], int(ok.sum())), z[ok]])
        new = _rsa_round(kept_c, kept_r, c, r[ok])
        kept_c, kept_r = np.vstack([kept_c, c[new]]), np.r_[kept_r, r[ok][new]]
    return kept_c[:, 0].copy(), kept_c[:, 1].copy(), kept_c[:, 2].copy(), kept_r, base_r


def wall_dumps() -> dict[float, Path]:
    """The LIGGGHTS cone-wall heaps in ``tests/data/heaps``: {wall angle (deg): dump path}."""
    found = {}
    for path in sorted(DATA.glob("dump.*.gz")):
        m = WALL_DUMP.match(path.name)
        if m:
            found[float(m["angle"].replace("p", "."))] = path
    return found


def cone_wall_heap(angle_deg: float):
    """A LIGGGHTS packing settled in a funnel whose wall stands at ``angle_deg``, upside down.

    The dump (``tests/data/heaps/make_cone_wall_heaps.py``) is the final frame of the funnel after
    the spheres above the strike-off level were deleted. Turned over (``z -> -z``) the funnel's
    wall, the cone the outer spheres rest against, becomes the flanks of a heap of ``angle_deg``.

    Returns
    -------
    x, y, z, r : (n,) float ndarrays, metres (the struck-off face, now the base, at ``z = 0``)
    floor_z : float, metres
        Height of the funnel's floor, now the flat top: the wall is the cone of radius
        ``0.005 + (floor_z - z) / tan(angle)`` (the deck's 10 mm floor).
    """
    from cotcal.parsers.dump import read_last_frame

    snap, _ = read_last_frame(wall_dumps()[angle_deg])
    x, y, r = (np.asarray(snap.data[c], dtype=float) for c in ("x", "y", "radius"))
    z = -np.asarray(snap.data["z"], dtype=float)
    shift = float(np.min(z - r))
    return x, y, z - shift, r, -shift


@functools.cache
def generated(kind: str, angle_deg: float, seed: int = 0):
    """One heap of a kind, built once per test session (read-only arrays).

    Returns what its maker returns: ``x, y, z, r, base_radius`` for ``filled`` and ``sparse``,
    ``x, y, z, r, floor_z`` for ``wall`` (whose ``seed`` is ignored: one LIGGGHTS heap per angle).
    """
    makers = {"filled": rsa_cone_heap, "sparse": plain_rsa_cone_heap}
    if kind == "wall":
        out = cone_wall_heap(angle_deg)
    elif kind in makers:
        out = makers[kind](angle_deg, seed=seed)
    else:
        raise ValueError(f"unknown heap kind {kind!r}; known: {KINDS}")
    for a in out[:4]:
        a.setflags(write=False)
    return out


def heap(kind: str, angle_deg: float, seed: int = 0):
    """``x, y, z, r`` (metres) of :func:`generated`."""
    return generated(kind, angle_deg, seed)[:4]


def seeds_of(kind: str) -> tuple[int, ...]:
    return (0,) if kind == "wall" else SEEDS
