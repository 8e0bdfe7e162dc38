"""The statistics of summary.json of the spread validation (pure: a test section and results).

- per condition: mean η, sd, 95 % t-interval, n, relative error vs the bench, how the feeder laid
  the material;
- ``effects``: the bench's effects (frequency at each baffle angle, baffle at each frequency),
  paired over common seeds, with the Welch interval and the pairs' correlation
  (:mod:`cotcal.stats.effects`);
- ``power``: replicates for a 95 % half-width of ``target_half_width_pct`` points;
- ``validation`` and ``status``: ``ok`` only when every run succeeded AND the validation passed,
  ``not_validated`` when the runs are complete but it failed, else ``incomplete``.
"""

from __future__ import annotations

import math
import statistics
from typing import Any

from cotcal.config import SpreadTest
from cotcal.stats.effects import replicates_needed, t_interval, two_factor_effects
from cotcal.vtests import spread_checks


def _pair_key(result: dict) -> Any:
    """What pairs replicates across conditions: the run seed (replicate k has the same seed in
    every condition, :func:`cotcal.vtests.spread.run_seed`), else the replicate index."""
    labels = result["labels"]
    return labels.get("seed", labels.get("replicate"))


def summarise(test: SpreadTest, results: list[dict]) -> dict[str, Any]:
    """Per condition mean, sd and 95 % t-interval vs measured, relative errors and their mean (the
    paper's 4.91 %), the bench's effects (:func:`effects_of`), replicate sizing (:func:`power`),
    the validation verdict (:func:`validation`) and the status it gives. Runs of the test's
    checks on itself (``labels["check"]``, :mod:`cotcal.vtests.spread_checks`) go to
    ``sensitivity`` and ``modulus_check`` only."""
    checks = [r for r in results if r["labels"].get("check")]
    results = [r for r in results if not r["labels"].get("check")]
    conditions: dict[str, Any] = {}
    rel_errors = []
    for cond in test.conditions:
        ok = [r for r in results if r["labels"]["condition"] == cond.name
              and r.get("status") == "ok"]
        etas = [r["responses"]["exposed_fraction_pct"] for r in ok]
        entry: dict[str, Any] = {
            "freq_hz": cond.frequency_hz, "baffle_deg": cond.baffle_angle_deg,
            "measured_pct": cond.measured_exposed_pct, "paper_simulated_pct":
                cond.paper_simulated_pct, "n_ok": len(ok),
            "n_failed": sum(1 for r in results if r["labels"]["condition"] == cond.name
                            and r.get("status") != "ok"),
            "replicates_pct": etas, "replicate_keys": [_pair_key(r) for r in ok],
        }
        if etas:
            mean = statistics.fmean(etas)
            entry["mean_pct"] = mean
            entry["sd_pct"] = statistics.stdev(etas) if len(etas) > 1 else math.nan
            entry["rel_error_pct"] = abs(mean - cond.measured_exposed_pct) \
                / cond.measured_exposed_pct * 100
            entry["on_belt_mean_pct"] = statistics.fmean(
                r["responses"]["exposed_on_belt_pct"] for r in ok)
            entry["residues_in_feeder_mean"] = statistics.fmean(
                r["responses"]["residues_feeder"] for r in ok)
            entry["box_emptied"] = sum(r["responses"]["box_emptied"] for r in ok)
            entry["vibration_time_mean_s"] = statistics.fmean(
                r["responses"]["vibration_time_s"] for r in ok)
            lo, hi = t_interval(etas)
            entry["ci95_half_width_pct"] = (hi - lo) / 2
            # η is a share: its mean lies in 0–100, so the interval is cut to it (coverage kept)
            entry["ci95_pct"] = [max(lo, 0.0), min(hi, 100.0)]
            # how the feeder laid the material (means over the runs that report it)
            for key in ("belt_kg_m2", "belt_kg_m2_weighted", "belt_layers",
                        "belt_layers_weighted", "belt_covered_fraction",
                        "belt_multi_layer_fraction", "discharge_time_s", "discharge_rate_kg_s"):
                vals = [r["responses"][key] for r in ok
                        if isinstance(r["responses"].get(key), (int, float))
                        and math.isfinite(r["responses"][key])]
                entry[f"{key}_mean"] = statistics.fmean(vals) if vals else math.nan
            rel_errors.append(entry["rel_error_pct"])
        if cond.paper_simulated_pct:
            entry["paper_rel_error_pct"] = abs(cond.paper_simulated_pct
                                               - cond.measured_exposed_pct) \
                / cond.measured_exposed_pct * 100
        conditions[cond.name] = entry
    out: dict[str, Any] = {
        "conditions": conditions,
        "mean_relative_error_pct": statistics.fmean(rel_errors) if rel_errors else math.nan,
        "paper_mean_relative_error_pct": test.paper_mean_relative_error_pct,
        "paper_mean_relative_error_source": test.paper_mean_relative_error_source,
        "n_conditions_with_results": len(rel_errors),
    }
    if test.identification is not None:  # the protocol: one condition fitted, the rest predicted
        fitted = test.identification.condition
        predicted = [e["rel_error_pct"] for n, e in conditions.items()
                     if n != fitted and "rel_error_pct" in e]
        for name, e in conditions.items():
            e["role"] = "identified on" if name == fitted else "predicted"
        out["identification_condition"] = fitted
        out["predicted_conditions"] = [n for n in conditions if n != fitted]
        out["predicted_mean_relative_error_pct"] = (statistics.fmean(predicted) if predicted
                                                    else math.nan)
    out["layer_response"] = layer_response(results)
    out["effects"] = effects_of(test, results)
    out["power"] = power(test, conditions, out["effects"])
    out["sensitivity"] = spread_checks.sensitivity(test, results, checks) if checks else None
    out["modulus_check"] = spread_checks.modulus_check(test, results, checks) if checks else None
    out["second_value"] = spread_checks.second_value(test, results, checks) if checks else None
    out["validation"] = validation(test, out)
    n_failed = sum(e["n_failed"] for e in conditions.values()) + sum(
        1 for r in checks if r.get("status") != "ok")
    complete = out["n_conditions_with_results"] == len(test.conditions) and not n_failed
    out["status"] = ("ok" if out["validation"]["passed"] else "not_validated") if complete \
        else "incomplete"
    if not complete:
        missing = [n for n, e in conditions.items() if not e["n_ok"]]
        out["message"] = "; ".join(
            ([f"{n_failed} run{'s' if n_failed != 1 else ''} failed"] if n_failed else [])
            + ([f"no result for {', '.join(missing)}"] if missing else []))
    return out


def layer_response(results: list[dict], key: str = "belt_layers_weighted") -> dict[str, Any]:
    """How η follows the stalk layer density on the belt, over every successful run of every
    condition: least-squares slope (points of η per stalk layer) with its 95 % interval, r, p, n.
    A metered machine holds the layer density; where η depends on it, this is how strongly."""
    from scipy import stats

    pairs = [(r["responses"][key], r["responses"]["exposed_fraction_pct"]) for r in results
             if r.get("status") == "ok" and isinstance(r["responses"].get(key), (int, float))
             and math.isfinite(r["responses"][key])]
    out: dict[str, Any] = {"x": key, "n": len(pairs)}
    if len(pairs) < 3 or len({p[0] for p in pairs}) < 2:
        return {**out, "line": "fewer than three runs with a layer density"}
    x, y = zip(*pairs, strict=True)
    fit = stats.linregress(x, y)
    half = float(stats.t.ppf(0.975, len(pairs) - 2)) * fit.stderr
    out.update(slope_pct_per_layer=fit.slope, slope_ci95=[fit.slope - half, fit.slope + half],
               r=fit.rvalue, p=fit.pvalue, x_range=[min(x), max(x)],
               share_at_100_pct=sum(1 for v in y if v >= 99.995) / len(y))
    out["line"] = (f"η {fit.slope:+.1f} points per stalk layer (95 % CI {fit.slope - half:+.1f} … "
                   f"{fit.slope + half:+.1f}, r = {fit.rvalue:.2f}, n = {len(pairs)} runs, layers "
                   f"{min(x):.2f}–{max(x):.2f}); {out['share_at_100_pct']:.0%} of the runs show "
                   "every residue")
    return out


def effects_of(test: SpreadTest, results: list[dict]) -> dict[str, dict[str, Any]]:
    """The bench's effects (frequency at each baffle angle, baffle at each frequency): paired
    over the replicates (common seeds) present in both conditions, with the Welch interval and the
    pairs' correlation for comparison, and the bench's difference (:mod:`cotcal.stats.effects`).
    Conditions are cells of (frequency, baffle angle); a second condition in the same cell is
    left out of the effects."""
    cells: dict[tuple[float, float], dict[str, Any]] = {}
    for cond in test.conditions:
        cell = (cond.frequency_hz, cond.baffle_angle_deg)
        if cell in cells:
            continue
        values = {_pair_key(r): r["responses"]["exposed_fraction_pct"] for r in results
                  if r["labels"]["condition"] == cond.name and r.get("status") == "ok"}
        cells[cell] = {"name": cond.name, "values": {k: v for k, v in values.items()
                                                     if k is not None},
                       "bench": cond.measured_exposed_pct, "paper": cond.paper_simulated_pct}
    return two_factor_effects(cells, (("frequency", "Hz"), ("baffle", "deg")))


def _power_line(n: int, half: float, need: int | None, target: float) -> str:
    if need is None:
        return f"n = {n}: no sd yet (two replicates at least are needed to size ±{target:g})"
    if math.isfinite(half) and half <= target:
        return f"n = {n}: ±{half:.2f} points ≤ ±{target:g}: reached"
    return (f"n = {n}: ±{half:.2f} points; ±{target:g} needs n = {need}"
            + (f" ({need - n} more)" if need > n else ""))


def power(test: SpreadTest, conditions: dict[str, dict], effects: dict[str, dict]) -> dict:
    """Replicates each condition mean and each effect need for a 95 % half-width of
    ``target_half_width_pct`` points, from the measured sd of η (of the paired differences for
    an effect; ``replicates_needed_unpaired`` from sd_hi² + sd_lo², what independent seeds would
    need), and whether the present n reaches it."""
    target = test.target_half_width_pct
    out: dict[str, Any] = {"target_half_width_pct": target, "confidence": 0.95,
                           "conditions": {}, "effects": {}}
    needs: dict[str, int | None] = {}
    for name, e in conditions.items():
        half = e.get("ci95_half_width_pct", math.nan)
        need = replicates_needed(e.get("sd_pct", math.nan), target)
        needs[name] = need
        out["conditions"][name] = {
            "n": e["n_ok"], "sd_pct": e.get("sd_pct", math.nan), "half_width_pct": half,
            "replicates_needed": need, "reached": bool(math.isfinite(half) and half <= target),
            "line": _power_line(e["n_ok"], half, need, target)}
    for key, eff in effects.items():
        half = (eff["ci95"][1] - eff["ci95"][0]) / 2
        need = replicates_needed(eff["sd_diff"], target)
        needs[key] = need
        out["effects"][key] = {
            "n_pairs": eff["n_pairs"], "sd_diff_pct": eff["sd_diff"], "half_width_pct": half,
            "replicates_needed": need,
            "replicates_needed_unpaired": replicates_needed(
                math.hypot(eff["sd_high"], eff["sd_low"]), target),
            "reached": bool(math.isfinite(half) and half <= target),
            "line": _power_line(eff["n_pairs"], half, need, target)}
    known = {k: v for k, v in needs.items() if v is not None}
    out["replicates_needed"] = max(known.values()) if len(known) == len(needs) and known else None
    reached = all(item["reached"] for group in ("conditions", "effects")
                  for item in out[group].values())
    out["reached"] = reached
    if reached:
        out["line"] = f"every condition and effect has a 95 % half-width ≤ ±{target:g} points"
    elif out["replicates_needed"] is None:
        out["line"] = (f"±{target:g} points: replicates cannot be sized yet (a condition or pair "
                       "has fewer than two runs)")
    else:
        worst = max(known, key=known.get)
        out["line"] = (f"±{target:g} points needs tests.spread.replicates = "
                       f"{out['replicates_needed']} (largest need: {worst})")
    return out


def validation(test: SpreadTest, summary: dict) -> dict[str, Any]:
    """The verdict: the mean relative error within ``mean_error_tolerance_pct`` AND every effect of
    the bench resolved (95 % interval excluding 0) with the bench's sign (at least one effect)."""
    # under the protocol the verdict is on the predicted conditions only (the fitted one is not a
    # test); the mean over all conditions stays beside it for comparison with the paper's
    predicted = "predicted_mean_relative_error_pct" in summary
    mre = summary["predicted_mean_relative_error_pct" if predicted else "mean_relative_error_pct"]
    tol = test.mean_error_tolerance_pct
    what = "predicted conditions' mean relative error" if predicted else "mean relative error"
    effects = summary["effects"]
    within = bool(math.isfinite(mre) and mre <= tol)
    resolved = [k for k, e in effects.items() if e["resolved"]]
    matched = [k for k, e in effects.items() if e["sign_matches_bench"]]
    signs_ok = bool(effects) and len(matched) == len(effects)
    reasons = []
    if not within:
        reasons.append(f"{what} {mre:.2f} % > {tol:g} %" if math.isfinite(mre)
                       else "no mean relative error (no condition has a result)")
    if not effects:
        reasons.append("no effect of the bench can be formed (the conditions differ in no single "
                       "factor)")
    for key, e in effects.items():
        lo, hi = e["ci95"]
        if not e["resolved"]:
            reasons.append(f"{key} not resolved: 95 % CI " + (
                f"{lo:+.2f} … {hi:+.2f} includes 0" if math.isfinite(lo)
                else f"undefined (n = {e['n_pairs']} pairs)"))
        elif not e["sign_matches_bench"]:
            reasons.append(f"{key} {e['sim_mean']:+.2f} has the opposite sign of the bench's "
                           f"{e['bench']:+.2f}")
    sens, mod = summary.get("sensitivity"), summary.get("modulus_check")
    if sens and sens["complete"] and not sens["discriminates"]:
        reasons.append("this test cannot tell the case's parameters from wrong ones (no "
                       "sensitivity variant moves η beyond its 95 % interval)")
    if mod and mod["complete"] and not mod["reduction_kept"]:
        reasons.append("the stalk modulus reduction changes the result (modulus check)")
    checks_ok = not (sens and sens["complete"] and not sens["discriminates"]) and not (
        mod and mod["complete"] and not mod["reduction_kept"])
    passed = within and signs_ok and checks_ok
    paper = test.paper_mean_relative_error_pct
    line = (f"{what} {mre:.2f} % {'≤' if within else '>'} {tol:g} % tolerance"
            + (f" (all {len(summary['conditions'])}: "
               f"{summary['mean_relative_error_pct']:.2f} %)" if predicted else "")
            + (f" (paper {paper:g} %)" if paper is not None else "")
            + f"; {len(matched)} of {len(effects)} effects resolved with the bench's sign")
    if reasons[int(not within):]:  # the mean error is in the line already
        line += " — " + "; ".join(reasons[int(not within):])
    return {"mean_relative_error_pct": mre, "tolerance_pct": tol, "on_predicted_only": predicted,
            "mean_error_within_tolerance": within,
            "paper_mean_relative_error_pct": test.paper_mean_relative_error_pct,
            "paper_source": test.paper_mean_relative_error_source,
            "effects": len(effects), "effects_resolved": len(resolved),
            "effects_sign_matched": len(matched), "effect_signs_match_bench": signs_ok,
            "discriminates": sens["discriminates"] if sens else None,
            "modulus_reduction_kept": mod["reduction_kept"] if mod else None,
            "passed": passed, "reasons": reasons, "line": line}
