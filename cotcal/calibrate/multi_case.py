"""``cotcal calibrate case CASE NAME``: the case's ``[calibration.<name>]`` on real LIGGGHTS runs
(:mod:`cotcal.calibrate.multi`), with the outputs every calibration writes: OUT/summary.json
(provenance, ``calibrated`` for ``--use``, report rows), OUT/material-card.json and OUT/runs.csv.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from cotcal.calibrate.family import IDENTIFIED_MAX_FRACTION
from cotcal.calibrate.multi import MultiSettings, run_multi
from cotcal.calibrate.targets import CaseEvaluator, calibration_targets
from cotcal.workspace import write_json_atomic


def run_case_calibration(case, name: str | None, out: Path | None, runner_settings, *, executor,
                         progress: bool = True, seed: int = 0, max_runs: int | None = None,
                         retry_failed: bool = False) -> dict:
    """Run ``[calibration.<name>]`` of ``case`` in ``out`` [default campaigns/<case>/<name>]."""
    name, section, space, targets = calibration_targets(case, name)
    out = Path(out or Path("campaigns") / case.case.name / name)
    evaluate = CaseEvaluator(case, targets, out, runner_settings, executor, progress=progress,
                             retry_failed=retry_failed)
    summary = run_multi(out, evaluate, settings_for(section, space, targets, max_runs, seed))
    return add_case_outputs(case, name, section, out, summary, evaluate.tests)


def settings_for(section, space, targets, max_runs: int | None, seed: int) -> MultiSettings:
    """The loop's settings from a ``[calibration.<name>]`` section (``max_runs`` overrides)."""
    return MultiSettings(
        space=space, targets=tuple(targets), replicates=section.replicates,
        max_runs=max_runs or section.max_runs, n_initial=section.initial_points,
        batch_size=section.batch_size, verify_chunk=section.verify_chunk,
        max_verify=section.max_verify, confidence=section.confidence, seed=seed)


def add_case_outputs(case, name: str, section, out: Path, summary: dict, tests: list[str]) -> dict:
    """Provenance, report rows and the material card on top of the loop's summary."""
    from cotcal import __version__
    from cotcal.config import case_hash, case_path

    family = summary["family"]
    ver = summary.get("verification") or {}
    params = (summary.get("solution") or {}).get("params")
    status = "calibrated" if summary["status"] == "verified" else f"not_calibrated ({summary['status']})"
    card = {"case": case.case.name, "case_hash": case_hash(case), "cotcal_version": __version__,
            "calibration": name, "description": section.description, "tests": tests,
            "strategy": summary["strategy"], "status": status, "parameters": params,
            "targets": summary["targets"],
            "verification": {"outcome": ver.get("outcome"), "n": ver.get("n"),
                             "confidence": ver.get("confidence"), "targets": ver.get("targets")}
            if ver else None,
            "credible_range_5_95": family.get("credible_range_5_95", {}),
            "identified": family.get("identified", {}), "credible_range_rule": family.get("rule")}
    write_json_atomic(out / "material-card.json", json.loads(json.dumps(card, default=float)))
    summary.update({
        "test": f"calibration.{name}", "tests": tests, "cotcal_version": __version__,
        "case": case_path(case), "case_name": case.case.name, "case_hash": case_hash(case),
        "out_dir": str(out), "material_card": "material-card.json",
        "liggghts_runs": summary["runs"]["total"] * len(tests),
        "report_rows": {
            "strategy": summary["strategy"], "status": summary["status"],
            "targets": {t["name"]: f"{t['test']}.{t['response']} = {t['value']:g} ± {t['tolerance']:g}"
                        for t in summary["targets"]},
            "evaluations (by stage; one run of every test each)": summary["runs"]["by_stage"],
            "solution": params,
            "verification": {k: _verified_text(v) for k, v in (ver.get("targets") or {}).items()},
            "verification runs / outcome": f"{ver.get('n')} / {ver.get('outcome')}" if ver else None,
            "credible range per factor (5–95 %)": {k: range_text(family, k)
                                                   for k in family.get("credible_range_5_95", {})},
            **limit_rows(family),
        },
    })
    write_json_atomic(out / "summary.json", json.loads(json.dumps(summary, default=float)))
    return summary


def _verified_text(v: dict) -> str:
    lo, hi = v["ci"]
    return (f"{v['mean']:.4g} (95 % CI {lo:.4g} … {hi:.4g}, n {v['n']}; band {v['band'][0]:.4g} … "
            f"{v['band'][1]:.4g}: {'inside' if v['inside'] else 'outside' if v['outside'] else 'undecided'})")


def range_text(family: dict, key: str, of: dict | None = None) -> str:
    """'lo … hi (x % of the box)', or 'not identified (…)' past the identification limit."""
    part = of if of is not None else family
    if key not in part.get("credible_range_5_95", {}):
        return "no consistent member"
    lo, hi = part["credible_range_5_95"][key]
    fraction = part["range_fraction_of_box"][key]
    if not part["identified"][key]:
        return f"not identified ({lo:.4g} … {hi:.4g} covers {fraction:.0%} of the box, > {IDENTIFIED_MAX_FRACTION:.0%})"
    return f"{lo:.4g} … {hi:.4g} ({fraction:.0%} of the box)"


LIMIT_LABELS = {"more_runs": "with any number of further runs",
                "exact_targets": "with exact targets too (tolerances alone)"}


def limit_rows(family: dict) -> dict:
    """Report rows of the family's limit (:func:`cotcal.calibrate.multi_family.family_limit`)."""
    limit = family.get("limit") or {}
    return {f"credible range {LIMIT_LABELS[name]}": {k: range_text(family, k, limit[name])
                                                     for k in family.get("credible_range_5_95", {})}
            for name in LIMIT_LABELS if name in limit}


def print_summary(summary: dict, echo) -> None:
    """Human-readable lines of a case-declared calibration."""
    runs = summary["runs"]
    stages = ", ".join(f"{k} {v}" for k, v in runs["by_stage"].items())
    echo(f"{summary.get('test', 'calibration')}: {summary['status']} after {runs['total']} evaluations "
         f"({stages}; {runs['failed']} failed, {runs['reused']} reused) = "
         f"{summary.get('liggghts_runs', runs['total'])} LIGGGHTS runs, {summary['wall_s']} s")
    for t in summary["targets"]:
        echo(f"  target {t['name']}: {t['test']}.{t['response']} = {t['value']:g} ± {t['tolerance']:g} "
             f"({t['source']})")
    solution = summary.get("solution")
    if solution:
        echo("  proposed: " + ", ".join(f"{k} = {v:.4g}" for k, v in solution["params"].items()))
        echo("    predicted: " + ", ".join(f"{k} {m:.4g} ± {s:.2g}" for k, (m, s) in solution["predicted"].items()))
    for ver in summary.get("verifications", []):
        echo(f"  verification {ver['point']} ({ver['outcome']}, {ver['n']} evaluations, {ver['looks']} looks):")
        for key, v in ver["targets"].items():
            echo(f"    {key}: {_verified_text(v)}")
    fam = summary["family"]
    echo(f"  parameter sets no target rules out (implausibility <= 3): {fam['n_consistent']} of "
         f"{fam['n_candidates']} candidates; 90 % ranges (5–95 %):")
    for key in summary["factors"]:
        echo(f"    {key}: {range_text(fam, key)}")
        for target, alone in fam.get("by_target", {}).items():
            echo(f"      from {target} alone: {range_text(fam, key, alone)}")
        for name, label in LIMIT_LABELS.items():
            if name in (fam.get("limit") or {}):
                echo(f"      {label}: {range_text(fam, key, fam['limit'][name])}")
    for key, e in (summary.get("evidence") or {}).get("targets", {}).items():
        need = e.get("runs_to_confirm_min")
        echo(f"  {key}: replicate scatter {e['noise_sd']:.3g} sd (pooled); a confirmation needs ≥ "
             f"{need if need is not None and math.isfinite(need) else '–'} runs at one point")
    if summary.get("message"):
        echo(f"  {summary['message']}")
