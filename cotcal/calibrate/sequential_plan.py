"""What ``--strategy sequential`` will cost, for ``cotcal plan CASE repose --strategy sequential``.

The start and the exploration follow from the case and the budget; the verification from the
single-run scatter σ: its line needs about N* = (t·σ / tol)² runs (the regression's variance at
the design centre is σ²/N; a crossing s steps off the centre adds a factor 1 + 1.5·s²). σ is not
known before runs measure it: it is taken from ``--noise-sd`` or from the campaign's own
``summary.json`` if one exists, else the verification is priced at what the budget leaves.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

from cotcal.calibrate.evaluator import FACTORS


def start_design(n_searched: int, max_runs: int, replicates: int) -> int:
    """Points of the space-filling start: 2k over the k searched factors, at least 4, never more
    than half the budget."""
    return max(min(4, max_runs // replicates), min(2 * n_searched, max_runs // (2 * replicates)))


def exploration_runs(max_runs: int, start_runs: int) -> int:
    """Runs after which the verification starts even if the surrogate is unsure: a sixth of the
    budget (at least the start). The line verification corrects a candidate's bias itself, so
    the runs are worth more there: on cotton (N* ≈ 900–1060 at the local σ of 14.5–15.8°) a
    quarter of 2000 left too little for the line's lever and moves."""
    return max(max_runs // 6, start_runs)


def measured_noise_sd(out: Path) -> float | None:
    """The pooled single-run sd an earlier campaign in ``out`` measured, if any."""
    try:
        summary = json.loads((Path(out) / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    value = (summary.get("evidence") or {}).get("noise_sd_deg")
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else None


def stage_run_counts(case, *, noise_sd: float | None = None, max_runs: int | None = None,
                     tolerance_pct: float = 2.0, out: Path | None = None) -> tuple[dict[str, int], dict]:
    """Runs per stage and the verification's terms (σ, its source, N*, the budget)."""
    from cotcal.calibrate.surrogate import SequentialSettings
    from cotcal.calibrate.verification import replicates_needed
    from cotcal.config import case_path
    from cotcal.vtests import repose

    test = repose.test_config(case)
    budget = max_runs or test.sequential_max_runs
    replicates = test.sequential_replicates
    n_searched = len(FACTORS) - len(test.factors.fixed())
    bounds = {f: tuple(getattr(test.factors, f)) for f in FACTORS}
    settings = SequentialSettings(target=test.target_angle_deg, bounds=bounds, tolerance_pct=tolerance_pct,
                                  n_initial=start_design(n_searched, budget, replicates),
                                  replicates=replicates, confidence=test.confidence, max_runs=budget)
    settings = replace(settings, explore_runs=exploration_runs(budget, settings.n_initial * replicates))
    initial = settings.n_initial * replicates
    explore = max(0, min(settings.exploration_budget, budget) - initial)
    source = "--noise-sd"
    if noise_sd is None:
        default_out = out or Path("campaigns") / Path(case_path(case)).stem / "repose-sequential"
        noise_sd, source = measured_noise_sd(default_out), f"{default_out}/summary.json"
    n_star = replicates_needed(noise_sd, settings.tolerance_deg, settings.confidence) \
        if noise_sd is not None else None
    left = budget - initial - explore
    verify = n_star if n_star is not None else left
    terms = {"budget": budget, "noise_sd_deg": noise_sd, "noise_sd_source": source if noise_sd else None,
             "tolerance_deg": settings.tolerance_deg, "confidence": settings.confidence,
             "runs_to_confirm_n_star": n_star, "fits_budget": None if n_star is None else n_star <= left}
    return {"initial": initial, "explore (at most)": explore, "verify (N*)": verify}, terms


def plan_notes(terms: dict) -> list[str]:
    """The verification's lines under the plan's table."""
    tol, conf = terms["tolerance_deg"], terms["confidence"]
    if terms["runs_to_confirm_n_star"] is None:
        return [f"verification: N* = (t·σ / {tol:.3g}°)² runs at {conf:.0%}, σ the single-run sd the "
                "start measures; priced here at what the budget leaves (pass --noise-sd SD, e.g. "
                "14.5 for the 12-sphere cotton heap, for an estimate)"]
    n_star = terms["runs_to_confirm_n_star"]
    lines = [f"verification: N* ≈ {n_star} runs at σ = {terms['noise_sd_deg']:.3g}° (from "
             f"{terms['noise_sd_source']}) for ±{tol:.3g}° at {conf:.0%}; a crossing s steps off the "
             "line's centre costs 1 + 1.5·s² times that"]
    if not terms["fits_budget"]:
        lines.append(f"the budget {terms['budget']} is below what the noise demands: the campaign "
                     "would stop noise_limited; raise --max-runs")
    return lines
