"""Declared settings of the pieces a case file names by string (extractors, mesh generators),
checked once at load.

Each piece declares its settings as ``{name: Setting(kind, default, doc)}``; :func:`check_settings`
turns the case's table into plain values or raises ValueError naming the setting, what was found
and what is expected (the case loader adds the file and the key).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

from cotcal.analysis.regions import parse_plane, parse_region, region_table

#: A setting without a default must be given.
REQUIRED = object()

KINDS = {
    "float": "a number",
    "positive": "a number > 0",
    "nonnegative": "a number >= 0",
    "count": "an integer >= 1",
    "bool": "true or false",
    "str": "a string",
    "filename": "a file name in the run directory (no / or ..)",
    "types": "a list of LIGGGHTS atom types (integers >= 1)",
    "window": "[START, END] in s with 0 <= START < END",
    "band": "[LOW, HIGH] with 0 <= LOW < HIGH <= 1",
    "vector3": "[x, y, z] in metres",
    "size2": "[a, b] in metres, both > 0",
    "size3": "[a, b, c] in metres, all > 0",
    "region": "a region table (box or cylinder)",
    "plane": "a plane table {point = [x, y, z], normal = [nx, ny, nz]}",
}


@dataclass(frozen=True)
class Setting:
    """One setting: ``kind`` (a key of :data:`KINDS`, or ``"choice"`` with ``choices``),
    its default (:data:`REQUIRED` if it must be given) and what it means."""

    kind: str
    default: Any = REQUIRED
    doc: str = ""
    choices: tuple[str, ...] = ()

    def describe(self) -> str:
        if self.kind == "choice":
            return " | ".join(repr(c) for c in self.choices)
        return KINDS[self.kind]


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def check_value(setting: Setting, value: Any) -> Any:
    """The plain value of one setting (regions and planes as normalised tables), or ValueError."""
    kind = setting.kind
    ok = True
    if kind == "float":
        ok = _number(value)
    elif kind == "positive":
        ok = _number(value) and value > 0
    elif kind == "nonnegative":
        ok = _number(value) and value >= 0
    elif kind == "count":
        ok = isinstance(value, int) and not isinstance(value, bool) and value >= 1
    elif kind == "bool":
        ok = isinstance(value, bool)
    elif kind == "str":
        ok = isinstance(value, str) and bool(value)
    elif kind == "filename":
        ok = isinstance(value, str) and bool(value) and "/" not in value and value not in (".", "..")
    elif kind == "choice":
        ok = value in setting.choices
    elif kind == "types":
        ok = (isinstance(value, list) and bool(value) and all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in value))
    elif kind in ("window", "band"):
        ok = (isinstance(value, list | tuple) and len(value) == 2 and all(_number(v) for v in value)
              and 0 <= value[0] < value[1] and (kind == "window" or value[1] <= 1))
    elif kind in ("vector3", "size2", "size3"):
        n = 2 if kind == "size2" else 3
        ok = (isinstance(value, list | tuple) and len(value) == n and all(_number(v) for v in value)
              and (kind == "vector3" or all(v > 0 for v in value)))
    elif kind == "region":
        return region_table(parse_region(value))
    elif kind == "plane":
        plane = parse_plane(value)
        return {"point": list(plane.point), "normal": list(plane.normal)}
    else:  # a typo in a declaration, not in a case file
        raise AssertionError(f"unknown setting kind {kind!r}")
    if not ok:
        raise ValueError(f"expected {setting.describe()}, found {value!r}")
    if kind in ("float", "positive", "nonnegative"):
        return float(value)
    if kind in ("window", "band", "vector3", "size2", "size3"):
        return [float(v) for v in value]
    return value


def check_settings(what: str, declared: dict[str, Setting], raw: dict[str, Any]) -> dict[str, Any]:
    """Every declared setting's value (defaults filled in); ValueError for an unknown or missing
    key or a bad value, naming ``what`` (e.g. ``extractor 'bulk_density'``) and the setting."""
    unknown = [k for k in raw if k not in declared]
    if unknown:
        key = unknown[0]
        close = difflib.get_close_matches(key, list(declared), n=1)
        hint = f" — did you mean `{close[0]}`?" if close else ""
        raise ValueError(f"{what} has no setting `{key}`{hint} Its settings: "
                         f"{', '.join(declared) or 'none'}")
    out = {}
    for name, setting in declared.items():
        if name not in raw:
            if setting.default is REQUIRED:
                raise ValueError(f"{what} needs setting `{name}` ({setting.describe()}: "
                                 f"{setting.doc})")
            out[name] = setting.default
            continue
        try:
            out[name] = check_value(setting, raw[name])
        except ValueError as err:
            raise ValueError(f"{what}, setting `{name}`: {err}") from None
    return out
