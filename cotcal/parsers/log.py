"""LIGGGHTS log files (LAMMPS format): thermo runs, errors, warnings, completion marker.

Like ``lammps.formats.LogFile``: a run starts at a ``Step`` header and ends at ``Loop time of``;
errors and warnings are collected, not raised — the caller decides what is fatal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cotcal.render import COMPLETION_MARKER


@dataclass(frozen=True)
class LogData:
    runs: tuple[dict[str, np.ndarray], ...]
    errors: tuple[str, ...]
    warnings: tuple[str, ...]
    completed: bool
    #: the text parsed (print lines a deck writes are read from it, e.g. ``COTCAL_STATUS``)
    text: str = field(default="", repr=False)


def parse_log(text: str) -> LogData:
    """Parse the text of a LIGGGHTS log (or its screen output)."""
    runs: list[dict[str, np.ndarray]] = []
    errors: list[str] = []
    warnings: list[str] = []
    completed = False
    header: list[str] | None = None
    rows: list[list[float]] = []

    def close_run() -> None:
        table = [r for r in rows if len(r) == len(header)] if header is not None else []
        if table:  # a run none of whose rows has the header's width has no table
            table = np.array(table, float)
            runs.append({name: table[:, i] for i, name in enumerate(header)})

    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("ERROR") or "exited on signal" in stripped:
            errors.append(stripped)
        elif stripped.startswith("WARNING"):
            warnings.append(stripped)
        elif stripped == COMPLETION_MARKER:  # the echoed `print` command has quotes: not equal
            completed = True
        if header is not None:
            if stripped.startswith("Loop time of"):
                close_run()
                header, rows = None, []
                continue
            parts = stripped.split()
            try:
                rows.append([float(p) for p in parts])
            except ValueError:
                continue  # interleaved messages (e.g. insertion reports) inside a run
        elif stripped.startswith("Step ") or stripped == "Step":
            header, rows = stripped.split(), []
    close_run()  # a truncated run still yields its rows
    return LogData(tuple(runs), tuple(errors), tuple(warnings), completed and not errors, text)


def read_log(path: str | Path) -> LogData:
    return parse_log(Path(path).read_text(errors="replace"))


def deck_timestep(text: str) -> float | None:
    """The time step (s) of the last ``timestep`` command echoed in a log (``-echo log`` writes
    each command after variable substitution), or None if the log shows none."""
    found = None
    for line in text.splitlines():
        words = line.split()
        if len(words) == 2 and words[0] == "timestep":
            try:
                found = float(words[1])
            except ValueError:
                continue  # the unsubstituted echo, e.g. `timestep ${dt}`
    return found
