"""`cotcal reproduce`: the paper end to end — drop → incline → roll → repose → spread → report.

Each stage is an ordinary resumable campaign in ``OUT/<stage>/`` and feeds its calibrated values
to the next ones (like ``--use``), so rerunning after an interruption continues where it stopped.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from cotcal.campaign import run_test_campaign
from cotcal.config import calibrated_overrides, load_case
from cotcal.runner import RunnerSettings
from cotcal.workspace import read_json, write_json_atomic

STAGES = ("drop", "incline", "roll", "repose", "spread")


def _stage_present(case, stage: str) -> bool:
    return getattr(case.tests, stage, None) is not None


def reproduce(case_file: Path, out: Path, settings: RunnerSettings, executor, *,
              overrides: list[str] | None = None, stages: tuple[str, ...] = STAGES,
              progress: bool = True, quick: bool = True) -> dict[str, Any]:
    """Run every stage in order, each with the calibrated values of the stages before it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    timeline: dict[str, Any] = {"stages": {}, "quick": quick}
    done_summaries: list[Path] = []
    for stage in STAGES:
        if stage not in stages:
            continue
        case = load_case(case_file, calibrated_overrides(done_summaries) + list(overrides or []))
        if not _stage_present(case, stage):
            timeline["stages"][stage] = {"status": f"skipped (no [tests.{stage}] in the case)"}
            continue
        start = time.monotonic()
        summary = run_test_campaign(stage, case, out / stage, settings, executor,
                                    progress=progress, quick=quick)
        timeline["stages"][stage] = {"status": summary.get("status", "?"),
                                     "wall_s": round(time.monotonic() - start, 1),
                                     "runs": summary.get("runs", {})}
        done_summaries.append(out / stage / "summary.json")
        write_json_atomic(out / "reproduce.json", timeline)
    return timeline


def previous_timeline(out: Path) -> dict | None:
    path = Path(out) / "reproduce.json"
    return read_json(path) if path.exists() else None
