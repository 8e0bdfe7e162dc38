"""What a calibration declared in the case file costs (``cotcal plan CASE calibration.NAME``): one
row per test its targets name, with that test's own cost of a run, times the evaluations the
budget allows (each evaluation runs every test once), and the start design's share of it."""

from __future__ import annotations

from typing import Any

from cotcal.calibrate.multi_twin import TARGET_REPLICATES
from cotcal.calibrate.targets import calibration_targets
from cotcal.config import Case


def per_run_cost(case: Case, test: str) -> dict[str, Any]:
    """The cost of one run of ``test`` as its own ``cotcal plan`` row gives it (no ``setup`` and
    ``runs``): the repose test's :func:`~cotcal.vtests.repose.run_cost`, a case-defined test's row."""
    from cotcal.vtests import get_test

    if test == "repose":
        return dict(get_test("repose").run_cost(case))
    row = get_test(test, case).plan(case)[0]
    return {k: v for k, v in row.items() if k not in ("setup", "runs")}


def plan_calibration(case: Case, name: str | None) -> tuple[list[dict[str, Any]], list[str]]:
    """``(rows, notes)``: a row per test at the budget's most (``runs`` = ``max_runs``
    evaluations), and notes on the start design, an early finish and a twin's extra runs."""
    name, section, _space, _targets = calibration_targets(case, name)
    tests = section.test_names()
    rows = [{"setup": test, "runs": section.max_runs, **per_run_cost(case, test)} for test in tests]
    start = section.initial_points * section.replicates
    per_evaluation = sum(r["est_wall_s_per_run"] for r in rows)
    notes = [
        f"[calibration.{name}]: at most max_runs = {section.max_runs} evaluations, each a run of "
        f"every test ({', '.join(tests)}: ≈ {per_evaluation:.3g} s of LIGGGHTS an evaluation); "
        f"the space-filling start takes {start} of them ({section.initial_points} points × "
        f"{section.replicates} replicates), and a result verified earlier ends sooner.",
        f"`cotcal twin case` adds {TARGET_REPLICATES} truth runs of each test "
        f"(≈ {TARGET_REPLICATES * per_evaluation:.3g} s).",
    ]
    return rows, notes
