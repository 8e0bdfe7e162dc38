"""The thermo check (all runs of a log at once) against its run-by-run form, and the parser against
the rules it was written to, on real logs and on random mixtures of the lines LIGGGHTS writes."""

from __future__ import annotations

import random

import numpy as np
import pytest

from cotcal.parsers.log import parse_log
from cotcal.render import COMPLETION_MARKER
from cotcal.runner import thermo_problem


def reference_parse(text: str):
    """The parser's rules, one line at a time (a run whose rows all have the wrong width has no
    table)."""
    runs, errors, warnings = [], [], []
    completed = False
    header, rows = None, []

    def close_run():
        table = [r for r in rows if len(r) == len(header)] if header is not None else []
        if table:
            table = np.array(table, float)
            runs.append({name: table[:, i] for i, name in enumerate(header)})

    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("ERROR") or "exited on signal" in stripped:
            errors.append(stripped)
        elif stripped.startswith("WARNING"):
            warnings.append(stripped)
        elif stripped == COMPLETION_MARKER:
            completed = True
        if header is not None:
            if stripped.startswith("Loop time of"):
                close_run()
                header, rows = None, []
                continue
            try:
                rows.append([float(p) for p in stripped.split()])
            except ValueError:
                continue
        elif stripped.startswith("Step ") or stripped == "Step":
            header, rows = stripped.split(), []
    close_run()
    return runs, errors, warnings, completed and not errors


def reference_thermo_problem(runs) -> str:
    for run in runs:
        for name, values in run.items():
            if not np.all(np.isfinite(values)):
                return f"simulation diverged: non-finite {name} in the thermo output"
        atoms = run.get("Atoms")
        if atoms is not None and len(atoms) and atoms[-1] < atoms.max():
            return (f"particles lost: {int(atoms.max())} → {int(atoms[-1])} atoms "
                    "(left the domain or blew apart)")
    return ""


def assert_same(text: str) -> None:
    log = parse_log(text)
    runs, errors, warnings, completed = reference_parse(text)
    assert (log.errors, log.warnings, log.completed) == (tuple(errors), tuple(warnings), completed)
    assert len(log.runs) == len(runs)
    for got, want in zip(log.runs, runs, strict=True):
        assert list(got) == list(want)
        for name in want:
            np.testing.assert_array_equal(got[name], want[name])
    assert thermo_problem(log) == reference_thermo_problem(runs)


@pytest.mark.parametrize("name", ["log.3.8.drop.1", "log.3.8.unknown-command.1"])
def test_real_logs(data_dir, name):
    assert_same((data_dir / "liggghts" / name).read_text(errors="replace"))


LINES = [
    "Step Atoms KinEng vmax", "  Step   Atoms  KinEng", "Step", "Steps 1 2", "Loop time of 0.01 on 1 procs",
    "  Loop time of 2", "ERROR: Lost atoms", "WARNING: tiny", "  WARNING: spaced  ", COMPLETION_MARKER,
    f'print "{COMPLETION_MARKER}"', "exited on signal 9",
    "INFO: Particle insertion ins1: inserted 3", "", "   ", "1 2 3", "1 2 3 4", "12 12 0.5 nan",
    "5 11 0.1 0.2", "6 12 inf 0.3", "7 13 0.2 0.1", "0 0.0", "x 1 2 3", "Memory usage per processor = 15",
]


@pytest.mark.parametrize("seed", range(100))
def test_random_logs(seed):
    rng = random.Random(seed)
    lines = [rng.choice(LINES) for _ in range(rng.randint(0, 60))]
    assert_same("\n".join(lines) + rng.choice(["", "\n"]))


@pytest.mark.parametrize("seed", range(60))
def test_random_settle_loops(seed):
    """Many short runs of the same header, as a repose settle loop writes, with a lost particle
    or a non-finite value in some of them."""
    rng = np.random.default_rng(seed)
    parts = []
    atoms = 12
    for _ in range(int(rng.integers(1, 70))):
        parts.append("    Step    Atoms         KinEng           vmax ")
        for _ in range(int(rng.integers(0, 4))):
            atoms -= int(rng.random() < 0.02)
            speed = rng.choice([rng.random(), np.nan, np.inf]) if rng.random() < 0.02 else rng.random()
            parts.append(f"  {int(rng.integers(1e6))}  {atoms}  {rng.random():.8g}  {speed:.8g} ")
        if rng.random() < 0.95:
            parts.append("Loop time of 0.00605813 on 1 procs for 149 steps with 12 atoms")
        parts.append("variable settle_pre string no")
    assert_same("\n".join(parts))
