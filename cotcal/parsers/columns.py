"""Whitespace-separated column files written by ``fix print ... file F title "a b c"``."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from cotcal.errors import ParseError

#: Bodies from this size on go to pandas' C parser first (~1 ms a call of fixed cost; a drop
#: run's 120 kB trajectory: 1.3 ms against 2.3 ms for the line filter and ``np.loadtxt``).
_FAST_MIN_CHARS = 1 << 16


#: Line breaks of ``str.splitlines`` besides "\n" (ASCII ones: the fast path takes ASCII only).
_OTHER_BREAKS = "\r\x0b\x0c\x1c\x1d\x1e"


def _columns_fast(text: str, names: list[str]) -> dict[str, np.ndarray] | None:
    """The columns of a plain body (every line after the title ``len(names)`` numbers, no
    comment or blank line) through pandas, or None: the caller then takes the line filter
    and ``np.loadtxt``, which also give the errors. Both parsers round every value correctly,
    so the arrays are the same (``tests/unit/parsers/test_log_columns.py``)."""
    start = text.find("\n") + 1
    # the checks search in place (no copy of the body: a drop run's is 120 kB)
    if start == 0 or len(text) - start < _FAST_MIN_CHARS or text.find("#", start) >= 0 \
            or text.find("\n\n", start) >= 0 or not text.isascii() \
            or any(c in text for c in _OTHER_BREAKS):
        return None
    import pandas as pd  # only once the body is large: light commands never import it

    try:
        frame = pd.read_csv(io.StringIO(text[start:]), sep=r"\s+", engine="c", header=None,
                            index_col=False, dtype=np.float64, na_filter=False,
                            quoting=csv.QUOTE_NONE, comment=None)
    except ValueError:  # a non-numeric or missing value: the slow path says which
        return None
    rows = text.count("\n", start) + (not text.endswith("\n"))
    if frame.shape != (rows, len(names)):
        return None
    # one (columns, rows) array, each column a contiguous row of it: a third of the per-column
    # Series look-ups' cost
    table = np.ascontiguousarray(frame.to_numpy(dtype=np.float64).T)
    return dict(zip(names, table, strict=True))


def parse_columns(text: str, source: str = "<text>") -> dict[str, np.ndarray]:
    """Columns by name. The first line is the title (optionally starting with ``#``)."""
    first = text.split("\n", 1)[0]
    names = first.lstrip("#").split()
    if names:
        fast = _columns_fast(text, names)
        if fast is not None:
            return fast
    lines = text.splitlines()
    if not lines:
        raise ParseError(f"{source}: empty file (did the run start?)")
    names = lines[0].lstrip("#").split()
    if not names:
        raise ParseError(f"{source}: first line must name the columns, found {lines[0]!r}")
    body = "\n".join(line for line in lines[1:] if line.strip() and not line.startswith("#"))
    if not body:
        raise ParseError(f"{source}: no data rows under the title {' '.join(names)!r}")
    try:
        table = np.loadtxt(io.StringIO(body), ndmin=2)
    except ValueError as err:
        # a truncated last line is the usual cause; keep the complete rows
        good = [row for row in body.splitlines() if len(row.split()) == len(names)]
        try:
            table = np.loadtxt(io.StringIO("\n".join(good)), ndmin=2)
        except ValueError:
            raise ParseError(f"{source}: non-numeric data ({err})") from None
    if table.shape[1] != len(names):
        raise ParseError(
            f"{source}: {table.shape[1]} columns of data but {len(names)} names ({' '.join(names)})"
        )
    return {name: table[:, i] for i, name in enumerate(names)}


def read_columns(path: str | Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.exists():
        raise ParseError(f"{path}: missing (the deck should have written it)")
    return parse_columns(path.read_text(errors="replace"), str(path))
