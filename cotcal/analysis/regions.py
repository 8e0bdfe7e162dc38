"""Regions and planes for the extractors of case-defined tests: which particles lie inside, and
how much of each sphere.

A region comes from a case file as a table and is checked once, at load
(:func:`parse_region`); every length is in metres:

- ``{shape = "box", lo = [x, y, z], hi = [x, y, z]}``: an axis-aligned box;
- ``{shape = "cylinder", axis = "z", center = [a, b], radius = R, span = [lo, hi]}``: a
  cylinder along ``axis`` (default ``z``), ``center`` in the two other coordinates (x, y for a
  vertical cylinder), ``span`` its extent along the axis.

A plane is ``{point = [x, y, z], normal = [nx, ny, nz]}``; the normal points in the direction of
flow ("past the plane" is the side it points to).

:func:`fraction_inside` gives the part of each sphere's volume inside a region: exact 0 or 1 for
spheres clear of the boundary, a fixed lattice of points inside the unit ball for the ones it
cuts (:data:`BALL_POINTS`, 4 169 points: the volume of a half-sphere is read to 0.1 %, a cap of
a tenth of the radius within 2 % of the sphere's volume).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Box:
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    @property
    def volume(self) -> float:
        return float(np.prod(np.subtract(self.hi, self.lo)))

    def contains(self, p: np.ndarray) -> np.ndarray:
        """``p``: (..., 3) points → (...,) bool."""
        return np.all((p >= self.lo) & (p <= self.hi), axis=-1)

    def clear(self, c: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(wholly inside, wholly outside) masks of spheres of centres ``c`` (n, 3), radii ``r``."""
        rr = r[:, None]
        inside = np.all((c - rr >= self.lo) & (c + rr <= self.hi), axis=1)
        outside = np.any((c + rr <= self.lo) | (c - rr >= self.hi), axis=1)
        return inside, outside


@dataclass(frozen=True)
class Cylinder:
    axis: int
    center: tuple[float, float]
    radius: float
    span: tuple[float, float]

    @property
    def volume(self) -> float:
        return math.pi * self.radius**2 * (self.span[1] - self.span[0])

    def _split(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        across = [i for i in range(3) if i != self.axis]
        rho = np.hypot(p[..., across[0]] - self.center[0], p[..., across[1]] - self.center[1])
        return rho, p[..., self.axis]

    def contains(self, p: np.ndarray) -> np.ndarray:
        rho, along = self._split(p)
        return (rho <= self.radius) & (along >= self.span[0]) & (along <= self.span[1])

    def clear(self, c: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rho, along = self._split(c)
        inside = (rho + r <= self.radius) & (along - r >= self.span[0]) & (along + r <= self.span[1])
        outside = (rho - r >= self.radius) | (along + r <= self.span[0]) | (along - r >= self.span[1])
        return inside, outside


Region = Box | Cylinder


@dataclass(frozen=True)
class Plane:
    point: tuple[float, float, float]
    normal: tuple[float, float, float]  # unit length

    def past(self, p: np.ndarray) -> np.ndarray:
        """Mask of points on the side the normal points to."""
        return (np.asarray(p) - self.point) @ np.asarray(self.normal) > 0


def _vector(raw: Any, n: int, what: str) -> tuple[float, ...]:
    if (not isinstance(raw, list | tuple) or len(raw) != n
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in raw)):
        raise ValueError(f"`{what}` must be a list of {n} numbers (metres), found {raw!r}")
    values = tuple(float(v) for v in raw)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"`{what}` must be finite, found {raw!r}")
    return values


def _only(raw: dict, allowed: set[str], what: str) -> None:
    extra = sorted(set(raw) - allowed)
    if extra:
        raise ValueError(f"{what}: unknown key(s) {', '.join(extra)}; allowed: "
                         f"{', '.join(sorted(allowed))}")


def parse_region(raw: Any) -> Region:
    """A :class:`Box` or :class:`Cylinder` from its case-file table; ValueError saying what is
    wrong and what a region looks like."""
    example = ('{shape = "box", lo = [x, y, z], hi = [x, y, z]} or {shape = "cylinder", '
               'center = [x, y], radius = R, span = [z_lo, z_hi]}')
    if not isinstance(raw, dict):
        raise ValueError(f"a region is a table, e.g. {example}; found {raw!r}")
    shape = raw.get("shape")
    if shape == "box":
        _only(raw, {"shape", "lo", "hi"}, "box region")
        lo, hi = _vector(raw.get("lo"), 3, "lo"), _vector(raw.get("hi"), 3, "hi")
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise ValueError(f"box region needs lo < hi in x, y and z, found lo {list(lo)}, "
                             f"hi {list(hi)}")
        return Box(lo, hi)
    if shape == "cylinder":
        _only(raw, {"shape", "axis", "center", "radius", "span"}, "cylinder region")
        axis = raw.get("axis", "z")
        if axis not in AXES:
            raise ValueError(f"cylinder region: axis must be x, y or z, found {axis!r}")
        radius = raw.get("radius")
        if not isinstance(radius, int | float) or isinstance(radius, bool) or not radius > 0:
            raise ValueError(f"cylinder region: radius must be a number > 0 (m), found {radius!r}")
        span = _vector(raw.get("span"), 2, "span")
        if not span[0] < span[1]:
            raise ValueError(f"cylinder region: span needs LOW < HIGH, found {list(span)}")
        return Cylinder(AXES[axis], _vector(raw.get("center"), 2, "center"), float(radius), span)
    raise ValueError(f"region shape must be \"box\" or \"cylinder\", found {shape!r}; e.g. {example}")


def parse_plane(raw: Any) -> Plane:
    """A :class:`Plane` from ``{point = [x, y, z], normal = [nx, ny, nz]}``."""
    if not isinstance(raw, dict):
        raise ValueError(f"a plane is a table {{point = [x, y, z], normal = [nx, ny, nz]}}, "
                         f"found {raw!r}")
    _only(raw, {"point", "normal"}, "plane")
    point, normal = _vector(raw.get("point"), 3, "point"), _vector(raw.get("normal"), 3, "normal")
    length = math.sqrt(sum(v * v for v in normal))
    if length == 0:
        raise ValueError("plane: normal must not be zero")
    return Plane(point, tuple(v / length for v in normal))


def region_table(region: Region) -> dict:
    """The case-file table of ``region`` (JSON-ready; :func:`parse_region` reads it back)."""
    if isinstance(region, Box):
        return {"shape": "box", "lo": list(region.lo), "hi": list(region.hi)}
    return {"shape": "cylinder", "axis": "xyz"[region.axis], "center": list(region.center),
            "radius": region.radius, "span": list(region.span)}


@lru_cache(maxsize=1)
def ball_points(per_axis: int = 20) -> np.ndarray:
    """Midpoints of a ``per_axis``³ lattice over [-1, 1]³ that lie inside the unit ball, (m, 3)."""
    g = (np.arange(per_axis) + 0.5) / per_axis * 2.0 - 1.0
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return p[np.einsum("ij,ij->i", p, p) <= 1.0]


BALL_POINTS = len(ball_points())


def fraction_inside(region: Region, centres, radii) -> np.ndarray:
    """Part of each sphere's volume inside ``region``, (n,) in [0, 1].

    ``centres``: (n, 3) float, metres; ``radii``: (n,) float, metres.
    """
    c = np.asarray(centres, float).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radii, float), (len(c),))
    inside, outside = region.clear(c, r)
    out = inside.astype(float)
    cut = ~inside & ~outside
    if cut.any():
        pts = c[cut][:, None, :] + r[cut][:, None, None] * ball_points()[None, :, :]
        out[cut] = region.contains(pts).mean(axis=1)
    return out
