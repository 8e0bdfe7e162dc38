"""The extractor library of case-defined tests: responses from parsed dumps and logs.

A case-defined test (``[tests.custom.<name>]``) names each response as
``{extractor = "<name>", ...settings}``. Every extractor here is a pure function over parsed
output (a :class:`~cotcal.parsers.dump.Snapshot`, a list of them with their times, or a
:class:`~cotcal.parsers.log.LogData`) and returns one float; :data:`EXTRACTORS` registers them by
name with the settings each takes (checked when the case is loaded, :mod:`cotcal.specs`).
Reading the files is :mod:`cotcal.vtests.custom`'s job.

| extractor | input | response |
|---|---|---|
| ``heap_angle`` | last frame | angle of repose of a heap, deg (the tangent flank fit of the repose test) |
| ``heap_height`` | last frame | apex of that heap above ``base_z``, m |
| ``bulk_density`` | last frame | particle mass in a region / its volume, kg/m³ |
| ``packing_fraction`` | last frame | particle volume in a region / its volume |
| ``mass_in_region`` | last frame | mass of the particles whose centre is inside, kg |
| ``count_in_region`` | last frame | number of particles whose centre is inside |
| ``mass_flow_rate`` | every frame | kg/s through a plane or out of a region over a time window |
| ``thermo`` | log | a thermo column (``c_…``, ``v_…``, ``atoms``, …) at the end, or its max/min/mean |
| ``printed`` | log | a number the deck printed (``print "TAG ${value}"``) at the end |

Plus ``python`` (``entry = "module:function"`` or ``"file.py:function"`` beside the case), run
by :mod:`cotcal.vtests.custom` for anything else.

Mass comes from the dump's ``mass`` column, else from ``radius`` and ``density``; ``types``
keeps only those LIGGGHTS atom types (needs the ``type`` column).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cotcal.analysis.regions import fraction_inside, parse_plane, parse_region
from cotcal.errors import MeasurementError
from cotcal.parsers.dump import Snapshot, require_columns
from cotcal.parsers.log import LogData
from cotcal.specs import REQUIRED, Setting

# ----------------------------------------------------------------------------- helpers


def _select(frame: Snapshot, types: list[int] | None) -> Snapshot:
    if types is None:
        return frame
    require_columns(frame, ["type"])
    return frame.select(np.isin(frame.data["type"], types))


def _centres(frame: Snapshot) -> np.ndarray:
    require_columns(frame, ["x", "y", "z"])
    return np.column_stack([frame.data["x"], frame.data["y"], frame.data["z"]]).astype(float)


def _masses(frame: Snapshot) -> np.ndarray:
    if "mass" in frame.data:
        return np.asarray(frame.data["mass"], float)
    if "radius" in frame.data and "density" in frame.data:
        r = np.asarray(frame.data["radius"], float)
        return 4.0 / 3.0 * math.pi * r**3 * np.asarray(frame.data["density"], float)
    require_columns(frame, ["mass"])  # raises, naming the columns present
    raise AssertionError("unreachable")


def _share(frame: Snapshot, region, partial: str) -> np.ndarray:
    """Per-particle share inside ``region``: 0/1 by centre, or the sphere's volume fraction."""
    c = _centres(frame)
    if partial == "centre":
        return parse_region(region).contains(c).astype(float)
    require_columns(frame, ["radius"])
    return fraction_inside(parse_region(region), c, np.asarray(frame.data["radius"], float))


# ----------------------------------------------------------------------------- last frame


def heap_angle(frame: Snapshot, warnings: list[str], *, base_z: float, n_views: int,
               flank: list[float], region: dict | None, types: list[int] | None,
               largest_cluster: bool, no_pile: str, height: bool = False) -> float:
    """Angle of repose (deg) of the heap in ``frame``: :func:`cotcal.analysis.heap.repose_angle`
    (side silhouettes at ``n_views`` azimuths, tangent flank fit over the ``flank`` band) on the
    particles inside ``region`` (their centre), and of those the largest group of touching
    spheres if ``largest_cluster``. A heap with no sphere resting on another (one layer) has no
    flank: ``no_pile = "fail"`` fails the run, ``"zero"`` records 0° as the paper's tables do.
    ``height``: return the apex height above ``base_z`` (m) instead."""
    from cotcal.analysis.clusters import heap_cluster
    from cotcal.analysis.heap import repose_angle

    frame = _select(frame, types)
    if region is not None:
        frame = frame.select(parse_region(region).contains(_centres(frame)))
    require_columns(frame, ["x", "y", "z", "radius"])
    x, y, z, r = (np.asarray(frame.data[k], float) for k in ("x", "y", "z", "radius"))
    if x.size == 0:
        raise MeasurementError("heap_angle: no particle in the region (or of the types) asked")
    if largest_cluster:
        keep = heap_cluster(x, y, z, r)
        if (~keep).any():
            warnings.append(f"heap_angle: {int((~keep).sum())} particles outside the largest "
                            "touching group left out (strays)")
        x, y, z, r = x[keep], y[keep], z[keep], r[keep]
    layered = bool(np.any(z - r > base_z + 0.5 * r))
    if not layered:
        message = (f"no pile: the {x.size} spheres lie in one layer on z = {base_z:g} m, "
                   "so the heap has no flank")
        if no_pile == "fail":
            raise MeasurementError(message + " (no_pile = \"zero\" records 0° instead)")
        warnings.append(message + "; recorded as 0°")
        return float(np.max(z + r) - base_z) if height else 0.0
    result = repose_angle(x, y, z, r, base_z=base_z, n_views=n_views, flank=tuple(flank))
    warnings += result.warnings
    return float(result.apex_height) if height else float(result.angle_deg)


def heap_height(frame: Snapshot, warnings: list[str], **settings) -> float:
    """Apex of the heap above ``base_z``, m (same heap as :func:`heap_angle`)."""
    return heap_angle(frame, warnings, height=True, **settings)


def bulk_density(frame: Snapshot, warnings: list[str], *, region: dict, types: list[int] | None,
                 partial: str) -> float:
    """Particle mass inside ``region`` over the region's volume, kg/m³. ``partial = "volume"``
    counts the part of each sphere inside (spheres the boundary cuts count in part); ``"centre"``
    counts a sphere whole when its centre is inside."""
    frame = _select(frame, types)
    mass = float(np.sum(_masses(frame) * _share(frame, region, partial)))
    return mass / parse_region(region).volume


def packing_fraction(frame: Snapshot, warnings: list[str], *, region: dict,
                     types: list[int] | None, partial: str) -> float:
    """Solid volume inside ``region`` over its volume (0–1); ``partial`` as for bulk_density."""
    frame = _select(frame, types)
    require_columns(frame, ["radius"])
    volume = 4.0 / 3.0 * math.pi * np.asarray(frame.data["radius"], float) ** 3
    return float(np.sum(volume * _share(frame, region, partial))) / parse_region(region).volume


def mass_in_region(frame: Snapshot, warnings: list[str], *, region: dict | None,
                   types: list[int] | None) -> float:
    """Mass of the particles whose centre is inside ``region`` (everywhere if none), kg."""
    frame = _select(frame, types)
    masses = _masses(frame)
    if region is None:
        return float(masses.sum())
    return float(masses[parse_region(region).contains(_centres(frame))].sum())


def count_in_region(frame: Snapshot, warnings: list[str], *, region: dict | None,
                    types: list[int] | None) -> float:
    """Number of particles whose centre is inside ``region`` (all if none)."""
    frame = _select(frame, types)
    if region is None:
        return float(frame.n_atoms)
    return float(np.count_nonzero(parse_region(region).contains(_centres(frame))))


# ----------------------------------------------------------------------------- every frame


def mass_flow_rate(frames: list[Snapshot], times: np.ndarray, warnings: list[str], *,
                   plane: dict | None, region: dict | None, window: list[float],
                   types: list[int] | None) -> float:
    """Mass-flow rate, kg/s, over ``window`` = [start, end] s of simulated time.

    Through ``plane``: the mass past the plane (on the side its normal points to) in each frame
    of the window, and the least-squares slope of it against time. Out of ``region``: minus that
    slope of the mass inside. Exactly one of the two. The slope of every frame in the window,
    not the difference of two, so a particle that happens to sit on the plane at the end counts
    for little. ``times``: (n_frames,) s, the frames' timesteps times the deck's time step.
    """
    if (plane is None) == (region is None):
        raise MeasurementError("mass_flow_rate needs exactly one of `plane` and `region`")
    t = np.asarray(times, float)
    use = (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)
    if use.sum() < 2:
        raise MeasurementError(
            f"mass_flow_rate: {int(use.sum())} dump frame(s) fall in the window {window[0]:g} … "
            f"{window[1]:g} s (frames at {t.min():.4g} … {t.max():.4g} s, {len(t)} in all); "
            "dump more often or widen the window")
    totals = []
    for frame in (f for f, keep in zip(frames, use, strict=True) if keep):
        frame = _select(frame, types)
        c, m = _centres(frame), _masses(frame)
        inside = parse_plane(plane).past(c) if plane is not None \
            else parse_region(region).contains(c)
        totals.append(float(m[inside].sum()))
    slope = float(np.polyfit(t[use], np.asarray(totals), 1)[0])
    return slope if plane is not None else -slope


# ----------------------------------------------------------------------------- log


def _bare(column: str) -> str:
    lower = column.lower()
    return lower[2:] if lower[:2] in ("c_", "v_", "f_") else lower


def thermo(log: LogData, warnings: list[str], *, column: str, reduce: str) -> float:
    """A thermo column over every run of the log that prints it (in order): its ``last`` value,
    or its ``max``, ``min`` or ``mean``. The column is named as in ``thermo_style`` or as in the
    log's header (``c_vmax`` or ``vmax``: LIGGGHTS prints a compute's or variable's name without
    its ``c_``/``v_``/``f_``; ``Atoms`` or ``atoms``: compared without case)."""
    series = []
    seen: set[str] = set()
    for run in log.runs:
        names = {_bare(name): name for name in run}
        seen.update(run)
        if _bare(column) in names:
            series.append(np.asarray(run[names[_bare(column)]], float))
    if not series:
        raise MeasurementError(f"thermo: no run of the log prints column {column!r}; columns "
                               f"printed: {', '.join(sorted(seen)) or 'none'} (add it to "
                               "thermo_style custom)")
    values = np.concatenate(series)
    reducers = {"last": lambda v: v[-1], "max": np.max, "min": np.min, "mean": np.mean}
    return float(reducers[reduce](values))


def printed(log: LogData, warnings: list[str], *, prefix: str, field: int) -> float:
    """The number in whitespace-separated field ``field`` (1 = first after the tag) of the last
    log line whose first word is ``prefix``: what ``print "PREFIX ${value}"`` wrote, e.g. a
    compute's value at the end (``variable m equal c_mass`` then ``print "MASS ${m}"``)."""
    found = None
    for line in log.text.splitlines():
        words = line.split()
        if words and words[0] == prefix:
            found = words
    if found is None:
        raise MeasurementError(f"printed: the deck printed no line starting with {prefix!r} "
                               f"(add `print \"{prefix} ${{value}}\"` to the template)")
    try:
        return float(found[field])
    except (IndexError, ValueError):
        raise MeasurementError(f"printed: field {field} of {' '.join(found)!r} is not a "
                               "number") from None


# ----------------------------------------------------------------------------- registry


@dataclass(frozen=True)
class Extractor:
    """An extractor: its function, what it reads (``frame``: the last frame of ``dump``;
    ``frames``: every frame of ``dump`` with its time; ``log``), its settings and its unit."""

    name: str
    function: Callable
    needs: str
    settings: dict[str, Setting]
    unit: str

    @property
    def doc(self) -> str:
        return (self.function.__doc__ or "").strip().split("\n\n")[0]


_DUMP = Setting("filename", "final.dump", "dump file in the run directory (dump custom text)")
_TYPES = Setting("types", None, "LIGGGHTS atom types to keep (default: all)")
_PARTIAL = Setting("choice", "volume", "volume: the part of each sphere inside; centre: whole "
                   "spheres whose centre is inside", ("volume", "centre"))
_REGION = Setting("region", REQUIRED, "where: {shape = \"box\", lo, hi} or {shape = \"cylinder\", "
                  "center, radius, span}")
_OPTIONAL_REGION = Setting("region", None, "where (default: the whole domain)")
_HEAP = {
    "dump": _DUMP, "types": _TYPES,
    "base_z": Setting("float", 0.0, "height of the base the heap stands on, m"),
    "n_views": Setting("count", 4, "side views, evenly over 180°"),
    "flank": Setting("band", [0.2, 0.8], "fitted height band, fractions of the apex height"),
    "region": Setting("region", None, "only particles whose centre is inside (default: all)"),
    "largest_cluster": Setting("bool", True, "keep the largest group of touching spheres only"),
    "no_pile": Setting("choice", "fail", "a single layer: fail the run, or record 0°",
                       ("fail", "zero")),
}

EXTRACTORS: dict[str, Extractor] = {e.name: e for e in (
    Extractor("heap_angle", heap_angle, "frame", _HEAP, "deg"),
    Extractor("heap_height", heap_height, "frame", _HEAP, "m"),
    Extractor("bulk_density", bulk_density, "frame",
              {"dump": _DUMP, "region": _REGION, "types": _TYPES, "partial": _PARTIAL}, "kg/m³"),
    Extractor("packing_fraction", packing_fraction, "frame",
              {"dump": _DUMP, "region": _REGION, "types": _TYPES, "partial": _PARTIAL}, "1"),
    Extractor("mass_in_region", mass_in_region, "frame",
              {"dump": _DUMP, "region": _OPTIONAL_REGION, "types": _TYPES}, "kg"),
    Extractor("count_in_region", count_in_region, "frame",
              {"dump": _DUMP, "region": _OPTIONAL_REGION, "types": _TYPES}, "1"),
    Extractor("mass_flow_rate", mass_flow_rate, "frames", {
        "dump": Setting("filename", REQUIRED, "dump file written every N steps during the flow"),
        "plane": Setting("plane", None, "flow through this plane (normal = flow direction)"),
        "region": Setting("region", None, "flow out of this region"),
        "window": Setting("window", REQUIRED, "[start, end] of simulated time, s"),
        "types": _TYPES}, "kg/s"),
    Extractor("thermo", thermo, "log", {
        "column": Setting("str", REQUIRED, "thermo column, as in the log's header"),
        "reduce": Setting("choice", "last", "which value", ("last", "max", "min", "mean"))}, ""),
    Extractor("printed", printed, "log", {
        "prefix": Setting("str", REQUIRED, "first word of the printed line"),
        "field": Setting("count", 1, "which number after it (1 = the first)")}, ""),
)}

#: The escape hatch, run by :mod:`cotcal.vtests.custom`: ``entry`` plus free settings.
PYTHON = "python"


def check_response(raw: dict) -> dict:
    """The checked settings of one response table (``extractor`` + settings), or ValueError."""
    import difflib

    from cotcal.specs import check_settings

    name = raw.get("extractor")
    settings = {k: v for k, v in raw.items() if k != "extractor"}
    if name == PYTHON:
        entry = settings.get("entry")
        if not isinstance(entry, str) or entry.count(":") != 1 or not all(entry.split(":")):
            raise ValueError(f"extractor 'python' needs `entry = \"module:function\"` (or "
                             f"\"file.py:function\" beside the case file), found {entry!r}")
        return {"extractor": PYTHON, **settings}
    if name not in EXTRACTORS:
        known = [*EXTRACTORS, PYTHON]
        close = difflib.get_close_matches(str(name), known, n=1)
        hint = f" — did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown extractor {name!r}{hint} Known: {', '.join(known)}")
    checked = check_settings(f"extractor {name!r}", EXTRACTORS[name].settings, settings)
    if name == "mass_flow_rate" and (checked["plane"] is None) == (checked["region"] is None):
        raise ValueError("extractor 'mass_flow_rate' needs exactly one of `plane` (flow through "
                         "it) and `region` (flow out of it)")
    return {"extractor": name, **checked}
