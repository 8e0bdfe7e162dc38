"""Twin experiments on a calibration declared in the case file (``cotcal twin case``): does it
recover a known truth from several responses?

1. **Truth.** The case with ``--truth KEY=VALUE`` overrides of the calibration's factors (a factor
   not given keeps the case's value; every value must lie inside its range). Every test the
   targets name runs ``target_replicates`` times there, with seeds from ``cotcal simulate``'s block
   (:data:`cotcal.simulate.SEED_OFFSET`), disjoint from the calibration's.
2. **Targets**: each target's mean at the truth, its standard error as ``value_sd``, the declared
   tolerance. A target whose 95 % half-width exceeds its tolerance is *imprecise* (the verdict
   then says inconclusive rather than fail for a near miss).
3. **Calibration** (:func:`cotcal.calibrate.multi.run_multi`) in OUT/calibration.
4. **Verdict per factor** by the rules of :func:`cotcal.calibrate.twin.judge_factor` (pass, fail,
   not identified, inconclusive), on the family consistent with every target, and beside it each
   target's own family: what one response alone would have said.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cotcal.calibrate.multi import MultiSettings, run_multi
from cotcal.calibrate.targets import TargetSpec, calibration_targets
from cotcal.calibrate.twin import judge_factor, overall_verdict
from cotcal.calibrate.verification import confidence_interval
from cotcal.errors import ConfigError
from cotcal.workspace import CampaignLock, write_json_atomic

CONFIDENCE = 0.95
#: Truth runs per test when ``--target-replicates`` is not given (also what ``cotcal plan`` adds).
TARGET_REPLICATES = 6


def parse_truth(space, truths: list[str] | None, case) -> dict[str, float]:
    """``--truth KEY=VALUE`` → the whole truth over the calibration's factors (ConfigError for a
    key that is no factor, a value that is no number or lies outside the factor's range)."""
    from cotcal.config import parse_overrides
    from cotcal.config.calibration import case_value

    given = dict(parse_overrides(truths))
    unknown = [k for k in given if k not in space.keys]
    if unknown:
        raise ConfigError(f"--truth {unknown[0]}: not a factor of this calibration (factors: "
                          f"{', '.join(space.keys)})")
    data = case.model_dump(mode="python")
    truth = {}
    for key in space.keys:
        value = given.get(key, case_value(data, key))
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"--truth {key}={value!r}: expected a number")
        lo, hi = space.bounds[key]
        if not lo <= value <= hi:
            raise ConfigError(f"--truth {key} = {value:g} lies outside its range [{lo:g}, {hi:g}], where "
                              "the calibration never looks; give a value inside it")
        truth[key] = float(value)
    return truth


def truth_targets(evaluate, targets: list[TargetSpec], truth: dict, replicates: int, seed: int) -> tuple[
        list[TargetSpec], dict]:
    """Run the truth ``replicates`` times; each target's mean and standard error become its value
    and value_sd."""
    from cotcal.simulate import SEED_OFFSET, SEED_STRIDE

    rows = [{**truth, "stage": "truth", "point": "truth", "replicate": SEED_OFFSET + SEED_STRIDE * seed + r}
            for r in range(replicates)]
    done = evaluate("truth", rows)
    stats, out = {}, []
    for t in targets:
        y = np.array([r[t.name] for r in done if math.isfinite(r[t.name])], float)
        if y.size < 2:
            raise ConfigError(f"the truth gave {y.size} successful run(s) of target {t.name!r} "
                              f"(test {t.test}): a target needs at least 2; see the truth's run directories")
        lo, hi = confidence_interval(y, CONFIDENCE) if np.ptp(y) > 0 else (float(y[0]), float(y[0]))
        se = float(y.std(ddof=1) / math.sqrt(y.size))
        stats[t.name] = {"n": int(y.size), "mean": float(y.mean()), "sd": float(y.std(ddof=1)),
                         "ci95": [lo, hi], "se": se, "half_width": (hi - lo) / 2,
                         "tolerance": t.tolerance, "precise": bool((hi - lo) / 2 <= t.tolerance)}
        out.append(TargetSpec(t.name, t.test, t.response, float(y.mean()), t.tolerance, se,
                              f"twin: mean of {y.size} runs at the truth"))
    return out, {"runs": len(done), "failed": sum(1 for r in done if r.get("status") != "ok"),
                 "targets": stats}


def run_twin(out: Path, evaluate, settings: MultiSettings, truth: dict, *, replicates: int,
             seed: int = 0) -> dict:
    """Simulate the truth, calibrate against it, judge each factor (OUT/summary.json)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with CampaignLock(out):
        targets, truth_stats = truth_targets(evaluate, list(settings.targets), truth, replicates, seed)
    calibration = run_multi(out / "calibration", evaluate, MultiSettings(
        **{**settings.__dict__, "targets": tuple(targets), "seed": seed}))
    calibrated = calibration["status"] == "verified"
    precise = all(s["precise"] for s in truth_stats["targets"].values())
    fam = calibration["family"]
    rows, alone = {}, {}
    for key in settings.space.keys:
        rows[key] = judge_factor(truth[key], settings.space.bounds[key],
                                 fam.get("credible_range_5_95", {}).get(key),
                                 calibrated=calibrated, status=calibration["status"],
                                 target_precise=precise)
        alone[key] = {name: judge_factor(truth[key], settings.space.bounds[key],
                                         part.get("credible_range_5_95", {}).get(key), calibrated=True)
                      ["verdict"] for name, part in fam.get("by_target", {}).items()}
    limit = {key: {name: {"range_fraction_of_box": part.get("range_fraction_of_box", {}).get(key),
                          "identified": part.get("identified", {}).get(key, False)}
                   for name, part in (fam.get("limit") or {}).items() if name != "rule"}
             for key in settings.space.keys}
    for key, row in rows.items():
        more = limit[key].get("more_runs", {})
        if row["verdict"] == "not identified" and more and not more["identified"]:
            fraction = more["range_fraction_of_box"]
            row["reason"] += (" — and more runs cannot identify it: with exact emulators the family "
                              "still covers " + (f"{fraction:.0%}" if fraction is not None else "all")
                              + " of the box (the tolerances and the targets' uncertainty bound it)")
    summary = {"test": "twin", "truth": truth, "truth_runs": truth_stats,
               "targets": [{"name": t.name, "value": t.value, "value_sd": t.value_sd,
                            "tolerance": t.tolerance} for t in targets],
               "calibration": {k: calibration[k] for k in ("status", "runs", "solution", "verification",
                                                           "message")},
               "factors": rows, "one_response_alone": alone, "family_limit": limit,
               "verdict": overall_verdict(rows)}
    write_json_atomic(out / "summary.json", summary)
    return summary


def run_case_twin(case, name: str | None, truths: list[str] | None, out: Path | None, runner_settings, *,
                  executor, replicates: int | None = None, seed: int = 0, max_runs: int | None = None,
                  progress: bool = True) -> dict:
    """``cotcal twin case CASE NAME --truth KEY=VALUE``: the above on real LIGGGHTS runs
    (``replicates`` truth runs per test, default :data:`TARGET_REPLICATES`)."""
    from cotcal.calibrate.multi_case import settings_for
    from cotcal.calibrate.targets import CaseEvaluator

    name, section, space, targets = calibration_targets(case, name)
    truth = parse_truth(space, truths, case)
    out = Path(out or Path("campaigns") / case.case.name / f"twin-{name}-s{seed}")
    evaluate = CaseEvaluator(case, targets, out, runner_settings, executor, progress=progress)
    return run_twin(out, evaluate, settings_for(section, space, targets, max_runs, seed), truth,
                    replicates=TARGET_REPLICATES if replicates is None else replicates, seed=seed)


def print_summary(summary: dict, echo) -> None:
    cal = summary["calibration"]
    echo(f"twin: verdict {summary['verdict']}; calibration {cal['status']} after {cal['runs']['total']} "
         f"evaluations; truth runs {summary['truth_runs']['runs']}")
    for name, s in summary["truth_runs"]["targets"].items():
        echo(f"  target {name}: {s['mean']:.5g} (95 % CI {s['ci95'][0]:.5g} … {s['ci95'][1]:.5g}, n {s['n']}; "
             f"tolerance {s['tolerance']:.3g}{'' if s['precise'] else ', imprecise'})")
    for key, row in summary["factors"].items():
        rng = row.get("range")
        text = f"{rng[0]:.4g} … {rng[1]:.4g}" if rng else "no range"
        echo(f"  {key}: truth {row['truth']:.4g}, range {text} → {row['verdict']} ({row['reason']}); "
             "alone: " + ", ".join(f"{k} {v}" for k, v in summary["one_response_alone"][key].items()))
