"""Whitespace-separated column files written by ``fix print ... file F title "a b c"``."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from cotcal.errors import ParseError


def parse_columns(text: str, source: str = "<text>") -> dict[str, np.ndarray]:
    """Columns by name. The first line is the title (optionally starting with ``#``)."""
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
