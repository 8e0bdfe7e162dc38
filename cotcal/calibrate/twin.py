"""Twin experiments on the repose calibration (``cotcal twin repose``): can it find a known truth?

1. **Target.** The repose test is simulated at the *truth* (the case's particle–particle values with
   ``--truth`` overrides) with seeds from ``cotcal simulate``'s block
   (:data:`cotcal.simulate.SEED_OFFSET`), disjoint from every calibration seed. The mean angle is
   the target. It is uncertain: its 95 % t interval has half-width h. By default the number of
   truth runs is sized (a pilot of :data:`PILOT_RUNS`, then :func:`replicates_needed`, at most
   :data:`AUTO_TARGET_MAX`) so that h <= the calibration tolerance t: then the truth's own mean
   angle is within ± t of the target (95 %), so a correct calibration's ± t family contains it.
2. **Calibration** at ``tests.repose.target_angle_deg = <target mean>``, factor box from the case
   (sequential strategy by default; the paper strategy reports a point, no range).
3. **Verdict per factor** from the reported 5–95 % credible range (``family.credible_range_5_95``):

   - *not identified*: the range covers more than :data:`IDENTIFIED_MAX_FRACTION` (70 %) of the
     factor's box width (the angle cannot tell its values apart; never a pass); the same rule
     labels the calibration's own ranges (:mod:`cotcal.calibrate.family`);
   - *inconclusive*: the calibration did not end calibrated (e.g. ``noise_limited``: its range is
     the surrogate's estimate, not a verified result), or the truth misses the range but lies in
     the range widened by h (the surrogate refit on all the calibration's runs, candidates within
     target ± (t + h)) while h > t — the miss may be the target's own error;
   - *pass*: truth inside the range; *fail*: outside (and outside the widened range, if h > t);
   - *fixed*: the case holds the factor at one value (LOW = HIGH): not calibrated, not judged.

   Overall: fail if any factor fails, not identified if none is identified, pass if every
   identified factor passes, else inconclusive.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from cotcal import __version__
from cotcal.calibrate.evaluator import FACTORS, RESPONSE
from cotcal.calibrate.family import IDENTIFIED_MAX_FRACTION, IMPLAUSIBILITY_CUTOFF
from cotcal.calibrate.verification import replicates_needed
from cotcal.errors import ConfigError
from cotcal.vtests import repose
from cotcal.workspace import CampaignLock, write_json_atomic

PILOT_RUNS = 12  # enough for a first sd; a quiet heap needs no more, a noisy one is sized up
AUTO_TARGET_MAX = 1000
CONFIDENCE = 0.95
SHORT = {"restitution": "e", "rolling_friction": "mur", "static_friction": "mus",
         "cohesion_energy_density": "k"}
RULE = (f"identified: the 5–95 % credible range is at most {IDENTIFIED_MAX_FRACTION:.0%} of the "
        "factor's box width; pass: identified, calibration calibrated, truth inside the range")


def parse_truths(truths: list[str] | None, material: str) -> dict[str, float]:
    """``--truth pairs.<m>-<m>.<factor>=VALUE`` → {factor: value}; only the repose factors."""
    from cotcal.config import parse_overrides

    pair = f"{material}-{material}"
    values = {}
    for key, value in parse_overrides(truths):
        parts = key.split(".")
        if len(parts) != 3 or parts[0] != "pairs" or parts[1] != pair or parts[2] not in FACTORS:
            raise ConfigError(f"--truth {key}: expected pairs.{pair}.<factor> with a factor of the "
                              f"repose calibration ({', '.join(FACTORS)}), e.g. "
                              f"--truth pairs.{pair}.cohesion_energy_density=700")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"--truth {key}={value!r}: expected a number")
        values[parts[2]] = float(value)
    return values


def judge_factor(truth: float, box, reported, *, calibrated: bool, status: str = "",
                 target_precise: bool = True, widened=None,
                 max_fraction: float = IDENTIFIED_MAX_FRACTION) -> dict:
    """One row of the verdict table (rules in the module docstring).

    ``box``, ``reported``, ``widened``: (lo, hi) in the factor's unit; ``reported`` None/empty when
    the calibration gave no range, ``widened`` the range widened by the target's uncertainty.
    """
    lo_b, hi_b = (float(v) for v in box)
    row = {"truth": truth, "box": [lo_b, hi_b], "range": None, "range_fraction_of_box": None,
           "inside": None, "identified": None,
           "range_with_target_uncertainty": list(widened) if widened else None,
           "inside_with_target_uncertainty": (widened[0] <= truth <= widened[1]) if widened else None}
    if not reported and hi_b > lo_b:
        row.update(verdict="no range", reason="the calibration reported no credible range")
        return row
    if hi_b <= lo_b:
        row.update(verdict="fixed", reason="held at the case's value (LOW = HIGH): not calibrated")
        return row
    lo, hi = (float(v) for v in reported)
    width = hi_b - lo_b
    fraction = (hi - lo) / width if width > 0 else 0.0
    inside = lo <= truth <= hi
    row.update(range=[lo, hi], range_fraction_of_box=fraction, inside=inside,
               identified=fraction <= max_fraction)
    if not row["identified"]:
        verdict, reason = "not identified", (f"the range covers {fraction:.0%} of the box "
                                             f"(> {max_fraction:.0%}): the response cannot tell")
    elif not calibrated:
        verdict, reason = "inconclusive", (f"the calibration ended {status or 'uncalibrated'}: its "
                                           "range is an estimate, not a verified result")
    elif inside:
        verdict, reason = "pass", "truth inside the credible range"
    elif not target_precise and row["inside_with_target_uncertainty"]:
        verdict, reason = "inconclusive", ("truth outside the range, but inside it widened by the "
                                           "target's own uncertainty (target CI wider than the tolerance)")
    else:
        verdict, reason = "fail", "truth outside the credible range"
    row.update(verdict=verdict, reason=reason)
    return row


def overall_verdict(rows: dict[str, dict]) -> str:
    verdicts = [r["verdict"] for r in rows.values()]
    if "fail" in verdicts:
        return "fail"
    judged = [v for v in verdicts if v not in ("not identified", "fixed")]
    if not judged:
        return "not identified"
    return "pass" if all(v == "pass" for v in judged) else "inconclusive"


def refit_surrogate(calibration_dir: Path, summary: dict, extra_deg: float,
                    truth: dict[str, float]) -> dict:
    """The sequential calibration's family refit on every one of its runs with the target's
    uncertainty widened to ``extra_deg`` (its 95 % half-width) in place of its standard error:
    the 5–95 % range per factor (``range_with_target_uncertainty``, None if empty or unfit) and
    the surrogate's prediction at the truth (``predicted_at_truth``: mean and variance-scaled sd
    of the mean angle, degrees, and the truth's implausibility)."""
    import pandas as pd

    from cotcal.calibrate.family import checked_fit, credible_family, implausibility, predict_at
    from cotcal.calibrate.surrogate import SequentialSettings, cohesion_ceiling

    empty = {"range_with_target_uncertainty": None, "predicted_at_truth": None}
    path = Path(calibration_dir) / "runs.csv"
    if not path.exists() or not math.isfinite(extra_deg):
        return empty
    runs = pd.read_csv(path).to_dict("records")
    got = summary["settings"]
    settings = SequentialSettings(
        target=summary["target_deg"], bounds={f: tuple(summary["bounds"][f]) for f in FACTORS},
        tolerance_pct=summary["tolerance_pct"], seed=got["seed"], n_candidates=got["n_candidates"],
        target_sd=max(float(got.get("target_sd") or 0.0), extra_deg))
    fit = checked_fit(runs, settings)
    if fit is None:
        return empty
    predicted = predict_at(fit, settings, truth)
    predicted["implausibility"] = float(implausibility(
        predicted["mean_deg"], predicted["sd_deg"], settings.target, settings.tolerance_deg,
        float(got.get("target_sd") or 0.0)))
    family = credible_family(runs, settings, cohesion_ceiling(runs, settings.bounds), fit)
    return {"range_with_target_uncertainty": family["credible_range_5_95"] or None,
            "predicted_at_truth": predicted}


def check_truth(case_file, overrides: list[str], truths: list[str] | None):
    """Load the case with and without the truth; refuse a truth outside the factor box or past the
    cohesion ceiling (:func:`cotcal.vtests.repose.check_cohesion`) before anything runs.

    Returns (case, truth case, the --truth values, the whole truth, the factor box, warnings).
    """
    from cotcal.config import load_case

    base = load_case(case_file, overrides)
    test = repose.test_config(base)
    given = parse_truths(truths, test.material)
    truth_case = load_case(case_file, list(overrides) + list(truths or []))
    pair = truth_case.pair(test.material, test.material)
    truth = {f: float(getattr(pair, f)) for f in FACTORS}
    bounds = {f: tuple(float(v) for v in getattr(test.factors, f)) for f in FACTORS}
    outside = [f"{f} = {truth[f]:g} (box {lo:g} … {hi:g})" for f, (lo, hi) in bounds.items()
               if not lo <= truth[f] <= hi]
    if outside:
        raise ConfigError("the truth lies outside the case's factor box [tests.repose.factors], where "
                          "the calibration never looks: " + "; ".join(outside))
    warnings = repose.check_cohesion(truth_case, [truth["cohesion_energy_density"]], test, "truth k")
    return base, truth_case, given, truth, bounds, warnings


def simulate_target(case, out: Path, settings, executor, *, seed: int, replicates: int | None,
                    tolerance_pct: float, progress: bool) -> dict:
    """The target: mean angle of repose of truth runs in ``out`` (sized to h <= tolerance unless
    ``replicates`` is given)."""
    from cotcal.simulate import run_simulation

    n = replicates or PILOT_RUNS
    for _ in range(4):
        sim = run_simulation("repose", case, out, settings, executor=executor, replicates=n,
                             seed=seed, progress=progress)
        stats = sim["responses"][RESPONSE]
        tol_deg = tolerance_pct / 100 * stats["mean"] if stats["n"] else math.nan
        half = (stats["ci95"][1] - stats["ci95"][0]) / 2
        if replicates or not math.isfinite(half) or half <= tol_deg or n >= AUTO_TARGET_MAX:
            break
        ok_fraction = max(stats["n"], 1) / n
        needed = replicates_needed(stats["sd"], tol_deg, CONFIDENCE) or AUTO_TARGET_MAX
        n = min(AUTO_TARGET_MAX, max(n + 1, math.ceil(1.1 * needed / ok_fraction)))
    return {**stats, "confidence": CONFIDENCE, "half_width_deg": half, "tolerance_deg": tol_deg,
            "precise": bool(math.isfinite(half) and half <= tol_deg),
            "replicates": n, "sized": "fixed" if replicates else "auto",
            "run_counts": sim["run_counts"], "seed_indices": sim["seed_indices"],
            "out_dir": "truth", "warnings": sim["notes"]}


def run_twin(case_file, overrides: list[str], truths: list[str] | None, out: Path, settings,
             executor, *, strategy: str = "sequential", seed: int = 0,
             target_replicates: int | None = None, max_runs: int | None = None,
             tolerance_pct: float = 2.0, replicates: int | None = None,
             progress: bool = True) -> dict:
    """Simulate the truth, calibrate against its mean, judge each factor; writes OUT/summary.json."""
    from cotcal.config import case_path, load_case
    from cotcal.progress import announce

    if strategy not in ("sequential", "paper"):
        raise ConfigError(f"--strategy {strategy!r}: expected 'sequential' or 'paper'")
    overrides = list(overrides)
    base, truth_case, given, truth, bounds, warnings = check_truth(case_file, overrides, truths)
    test = repose.test_config(base)
    tol_pct = tolerance_pct if strategy == "sequential" else test.tolerance_pct
    out = Path(out)
    start = time.monotonic()
    with CampaignLock(out):
        announce(f"twin: simulating the truth ({', '.join(f'{k} = {v:g}' for k, v in truth.items())})",
                 enabled=progress, log_dir=out)
        target = simulate_target(truth_case, out / "truth", settings, executor, seed=seed,
                                 replicates=target_replicates, tolerance_pct=tol_pct,
                                 progress=progress)
        if not (target["n"] and 0 < target["mean"] < 90):
            raise ConfigError(f"the truth gives a mean angle of {target['mean']:.3g}° over "
                              f"{target['n']} successful runs: no usable target (a mean of 0° is "
                              "'no pile'); pick a truth that builds a heap")
        announce(f"twin: calibrating ({strategy}) against {target['mean']:.3f}° "
                 f"± {target['half_width_deg']:.3f}°", enabled=progress, log_dir=out)
        calib_case = load_case(case_file, overrides + list(truths or [])
                               + [f"tests.repose.target_angle_deg={target['mean']!r}"])
        calibration = _calibrate(calib_case, out / "calibration", settings, executor,
                                 strategy=strategy, seed=seed, max_runs=max_runs,
                                 target_sd=target["sd"] / math.sqrt(target["n"]),
                                 tolerance_pct=tol_pct, replicates=replicates, progress=progress)
        if target["run_counts"]["failed"]:
            warnings.append(f"{target['run_counts']['failed']} of {target['run_counts']['total']} truth "
                            "runs failed (truth/results.csv has the reasons); the target is the mean "
                            "of the others")
        if not target["precise"]:
            warnings.append(
                f"the target's 95 % CI half-width {target['half_width_deg']:.3f}° is wider than the "
                f"calibration tolerance {target['tolerance_deg']:.3f}° ({target['replicates']} truth "
                "runs): the reported ranges assume an exact target; misses within the widened range "
                "are inconclusive")
        ceiling = (calibration.get("evidence") or {}).get("cohesion_ceiling")
        if ceiling is not None and ceiling >= bounds["cohesion_energy_density"][1]:
            ceiling = None  # no run sank: the box's own top, not a ceiling found
        if ceiling is not None and truth["cohesion_energy_density"] > ceiling:
            warnings.append(f"truth k = {truth['cohesion_energy_density']:g} J/m³ is above the cohesion "
                            f"ceiling the calibration found from sinking runs ({ceiling:.0f} J/m³): "
                            "it never searched there")
        status = calibration["status"]
        calibrated = status in (("verified",) if strategy == "sequential" else ("ok",))
        reported = (calibration.get("family") or {}).get("credible_range_5_95") or {}
        refit = refit_surrogate(out / "calibration", calibration, target["half_width_deg"], truth) \
            if strategy == "sequential" else {}
        widened = refit.get("range_with_target_uncertainty")
        at_truth = refit.get("predicted_at_truth")
        if at_truth and at_truth["implausibility"] > IMPLAUSIBILITY_CUTOFF:
            warnings.append(
                f"the surrogate (refit on the calibration's runs) predicts {at_truth['mean_deg']:.2f} "
                f"± {at_truth['sd_deg']:.2f}° at the truth, whose own runs give {target['mean']:.2f}° "
                f"(implausibility {at_truth['implausibility']:.1f} > {IMPLAUSIBILITY_CUTOFF:g}): "
                "it is wrong there, so its family (and credible ranges) can exclude the truth")
        if ceiling is not None and 0 <= ceiling - truth["cohesion_energy_density"] <= 0.05 * (
                bounds["cohesion_energy_density"][1] - bounds["cohesion_energy_density"][0]):
            warnings.append(f"truth k = {truth['cohesion_energy_density']:g} J/m³ is within 5 % of the box "
                            f"below the cohesion ceiling found from sinking runs ({ceiling:.0f} J/m³): "
                            "the k range is cut off there, so a pass on k is partly the ceiling's doing")
        rows = {f: judge_factor(truth[f], bounds[f], reported.get(f), calibrated=calibrated,
                                status=status, target_precise=target["precise"],
                                widened=(widened or {}).get(f)) for f in FACTORS}
        solution = (calibration.get("solution") or (calibration.get("fit") or {}).get("solution") or {})
        summary = {
            "kind": "twin", "test": "repose", "case": case_path(base), "case_name": base.case.name,
            "cotcal_version": __version__, "out_dir": str(out), "strategy": strategy, "seed": seed,
            "truth": truth, "truth_given": given, "target": target,
            "calibration": {"strategy": strategy, "status": status, "calibrated": calibrated,
                            "out_dir": "calibration", "tolerance_pct": tol_pct,
                            "runs": calibration.get("runs"), "message": calibration.get("message"),
                            "solution": solution.get("params"),
                            "credible_range_5_95": reported or None,
                            "range_with_target_uncertainty": widened,
                            "surrogate_at_truth": refit.get("predicted_at_truth")},
            "identification_rule": RULE, "factors": rows, "verdict": overall_verdict(rows),
            "warnings": list(dict.fromkeys(warnings + list(target.pop("warnings")))),
            "wall_s": round(time.monotonic() - start, 1),
        }
        write_json_atomic(out / "summary.json", summary)
    return summary


def _calibrate(case, out: Path, settings, executor, *, strategy: str, seed: int, max_runs: int | None,
               target_sd: float,
               tolerance_pct: float, replicates: int | None, progress: bool) -> dict:
    if strategy == "sequential":
        from cotcal.calibrate.sequential import run_sequential_repose

        return run_sequential_repose(case, out, settings, executor=executor, progress=progress,
                                     seed=seed, max_runs=max_runs, tolerance_pct=tolerance_pct,
                                     target_sd=target_sd,
                                     **({"replicates": replicates} if replicates else {}))
    from cotcal.calibrate.paper import run_calibration

    return run_calibration(case, out, settings, executor=executor, progress=progress,
                           replicates=replicates, seed=seed)


def default_out(case_name: str, given: dict[str, float], seed: int, strategy: str) -> Path:
    tag = "-".join(f"{SHORT[f]}{v:g}" for f, v in given.items()) or "case"
    suffix = "" if strategy == "sequential" else f"-{strategy}"
    return Path("campaigns") / case_name / f"twin-repose-{tag}-s{seed}{suffix}"


def print_summary(summary: dict, echo) -> None:
    t, cal = summary["target"], summary["calibration"]
    lo, hi = t["ci95"]
    echo(f"twin experiment ({summary['strategy']}): verdict {summary['verdict']}")
    echo("  truth: " + ", ".join(f"{f} = {v:g}" for f, v in summary["truth"].items()))
    echo(f"  target: {t['mean']:.3f}° from {t['n']} truth runs, 95 % CI {lo:.3f} … {hi:.3f}° "
         f"(± {t['half_width_deg']:.3f}° vs tolerance ± {t['tolerance_deg']:.3f}°)")
    runs = cal.get("runs") or {}
    echo(f"  calibration: {cal['status']} after {runs.get('total')} runs → {summary['out_dir']}/calibration")
    for f, row in summary["factors"].items():
        rng = f"{row['range'][0]:.4g} … {row['range'][1]:.4g}" if row["range"] else "none"
        echo(f"    {f}: truth {row['truth']:g}, range {rng} → {row['verdict']} ({row['reason']})")
    echo(f"  rule: {summary['identification_rule']}")
    for warning in summary["warnings"]:
        echo(f"  warning: {warning}")
