"""Sequential, surrogate-based calibration of the repose factors (``--strategy sequential``).

The paper's protocol spends most of its runs on a fixed design. Here the runs go where the
answer is, and the replicate scatter (sd ~15° for the 12-sphere heap) is modelled, not ignored:

1. a space-filling start: a scaled Latin hypercube of ``n_initial`` points over the case's factor
   box, each with ``replicates`` insertion seeds (the replicates measure the scatter);
2. a Gaussian-process surrogate (scikit-learn; Matérn-5/2 with one length scale per factor) on the
   *point means*, each with its own noise variance σ²/n (σ² pooled over the replicated points:
   "stochastic kriging"), so a point verified by 500 runs weighs as it should; a small white term
   absorbs what the smooth surface cannot follow. Batches of ``batch_size`` points minimise the
   lower confidence bound on the distance to the target, ``|μ(x) − T| − κ σ(x)``, with "kriging
   believer" fantasies so a batch does not collapse on one point; batches run in parallel;
3. when the surrogate puts a point within half the tolerance of the target and is sure of it to
   within the tolerance (or the exploration budget is spent), a *verification along a line*
   (:mod:`cotcal.calibrate.line_verification`): replicated runs at three levels on the line
   through that point along the surrogate's gradient, a straight-line fit, the reported solution
   where the line crosses the target, confirmed when the regression's t interval there lies inside
   target ± tolerance and the line shows no lack of fit against pure error. Its cost is about
   N* = (t·σ/tol)² runs whatever the candidate's bias (one point a few tenths off would need
   several N*); it predicts N* after its first look (≤ 30 runs) and moves along the line when the
   crossing lies beyond its levels. The runs of a verification that does not confirm join the
   data as precise points (one per level) and the loop goes on;
4. if even the optimistic bound max μ + 2σ over the box stays below the target (or min μ − 2σ
   above it), the point where the surrogate sees the best chance is measured (one probe per
   searched factor at most), and if the bound still stays short the target is declared
   unreachable with that evidence — parameters are never pushed past the case's physical box.
   If the budget left cannot confirm any mean at the measured scatter (``replicates_needed`` >
   runs left), the campaign stops as ``noise_limited`` and says how many runs it would take.

Reported: the proposed solution, the family of parameter sets the evidence cannot rule out (a
manifold, not a point; history matching on the surrogate refit on every run, its variance checked
by leave-one-out: :mod:`cotcal.calibrate.family`) and a 90 % credible range per factor (5–95 % of
that family), labelled "not identified" when it covers most of the factor's box.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from cotcal.calibrate.evaluator import FACTORS, RESPONSE, Evaluator
from cotcal.calibrate.family import credible_family, emulator_text, range_text
from cotcal.calibrate.line_verification import LineVerificationSettings, line_through, verify_along_line
from cotcal.calibrate.sequential_output import edge_note, mean_wall, write_outputs
from cotcal.calibrate.surrogate import (
    K_INDEX,
    SequentialSettings,
    Surrogate,
    active_factors,
    cohesion_ceiling,
    embed,
    group_points,
    propose_batch,
    unit_to_natural,
)
from cotcal.calibrate.verification import replicates_needed
from cotcal.errors import StatsError
from cotcal.progress import LoopProgress
from cotcal.workspace import CampaignLock, write_json_atomic

#: Seed indices of sequential runs start here, 50 000 per campaign seed (apart from the paper
#: strategy's, which stay below 1 000 000).
SEED_OFFSET = 1_000_000


SEED_STRIDE = 50_000


def check_budget(seed: int, max_runs: int, n_initial: int, replicates: int, *,
                 budget_name: str = "--max-runs", start_names: str = "--replicates") -> None:
    """The checks every sequential loop makes of its seed and budget before it runs anything:
    a campaign seed 0 … 9 (each owns a block of SEED_STRIDE insertion seeds) and a budget that
    holds the space-filling start. ``budget_name``/``start_names``: how the caller's user sets
    them (a command-line flag, or a key of the case's ``[calibration.<name>]``)."""
    if not 0 <= seed < 10 or max_runs > SEED_STRIDE:
        raise StatsError(f"--seed {seed} / {budget_name} {max_runs}: expected a seed 0 … 9 and at "
                         f"most {SEED_STRIDE} runs (each campaign seed owns a block of insertion seeds)")
    if n_initial * replicates > max_runs:
        raise StatsError(f"the space-filling start ({n_initial} points × {replicates} replicates) "
                         f"needs more runs than {budget_name} {max_runs}; raise {budget_name} or "
                         f"lower {start_names}")


def run_sequential(out: Path, evaluate: Evaluator, settings: SequentialSettings, *,
                   pair: str = "particle-particle") -> dict:
    """Run the loop in ``out`` (resumable: every run goes through the point store).

    ``pair`` names the calibrated values in ``summary["calibrated"]`` (``"<pair>.<factor>"``, the
    case's ``<material>-<material>``, so ``--use`` applies them).
    """
    from scipy.stats import chi2, qmc

    if settings.replicates < 2:
        raise StatsError("--strategy sequential needs >= 2 replicates per point (they measure the "
                         "scatter the surrogate is told about)")
    check_budget(settings.seed, settings.max_runs, settings.n_initial, settings.replicates)
    active = active_factors(settings.bounds)
    if not active.any():
        raise StatsError("every repose factor is held fixed (LOW = HIGH in [tests.repose.factors]): "
                         "there is nothing to calibrate; give at least one factor a range")
    n_active = int(active.sum())
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # space-filling designs over the searched factors only (a fixed factor is 0 in the unit cube)
    all_candidates = embed(qmc.Sobol(d=n_active, seed=settings.seed + 1).random(settings.n_candidates),
                           active)
    target, tol = settings.target, settings.tolerance_deg
    runs: list[dict] = []
    history: list[dict] = []
    verifications: list[dict] = []
    next_seed = SEED_OFFSET + SEED_STRIDE * settings.seed
    start = time.monotonic()

    def take_seed() -> int:
        nonlocal next_seed
        next_seed += 1
        return next_seed - 1

    def evaluate_rows(stage: str, params: list[dict], copies: int) -> list[dict]:
        """``copies`` fresh seeds at each parameter set; each set is one design point."""
        rows = []
        for p in params:
            label = f"{stage}-{len({r['point'] for r in runs}) + len(rows) // copies}"
            rows += [{**p, "stage": stage, "point": label, "replicate": take_seed()} for _ in range(copies)]
        done = evaluate(stage, rows)
        runs.extend(done)
        return done

    def pooled_scatter() -> tuple[float, int]:
        """The within-point sd pooled over every replicated point so far, and its dof."""
        data = group_points(runs, settings.bounds)
        dof = int(np.maximum(data.n - 1, 0).sum())
        return (math.sqrt(data.pooled_var) if dof else math.nan), dof

    def verify(model: Surrogate, x0: np.ndarray, predicted: tuple[float, float], ceiling: float,
               needed: int | None) -> dict:
        """The local-regression verification along the surrogate's gradient through ``x0``
        (:mod:`cotcal.calibrate.line_verification`); its levels are design points of their own,
        so a verification that does not confirm leaves precise points for the surrogate."""
        label = f"verify-{len(verifications)}"
        line = line_through(model, x0, active, tol, K_INDEX, ceiling)

        def run_levels(levels: list[tuple[float, int]]) -> list[tuple[float, np.ndarray]]:
            rows = []
            for s, copies in levels:
                params = unit_to_natural(line.at(s), settings.bounds)[0]
                rows += [{**params, "stage": "verify", "point": f"{label}@{s:+.4f}",
                          "replicate": take_seed()} for _ in range(copies)]
            runs.extend(done := evaluate("verify", rows))
            return [(s, np.array([d.get(RESPONSE, np.nan) for d in done
                                  if d.get("status") == "ok" and d["point"] == f"{label}@{s:+.4f}"], float))
                    for s, _ in levels]

        guard_sd, guard_dof = pooled_scatter()
        record = verify_along_line(
            run_levels, line, LineVerificationSettings(
                target, tol, settings.confidence, chunk=3 * settings.verify_chunk,
                min_per_level=max(2, math.ceil(settings.min_verify_chunk / 3)),
                max_runs=settings.max_verify, expected_runs=needed),
            settings.max_runs - len(runs), guard_sd=guard_sd, guard_dof=guard_dof,
            note=getattr(evaluate, "note", lambda text: None))
        params = unit_to_natural(line.at(record["s_star"]), settings.bounds)[0]
        at_solution, at_solution_sd = model.predict(line.at(record["s_star"])[None, :])
        record.update({"params": params, "predicted": predicted[0], "predicted_sd": predicted[1],
                       "predicted_at_solution": [float(at_solution[0]), float(at_solution_sd[0])],
                       "confidence": settings.confidence,
                       "rel_error_pct": abs(record["mean"] - target) / target * 100,
                       "runs_so_far": len(runs)})
        verifications.append(record)
        return record

    probed: list[dict] = []  # where a claim of "unreachable" was checked by measuring
    with CampaignLock(out):
        lhs = embed(qmc.LatinHypercube(d=n_active, seed=settings.seed).random(settings.n_initial),
                    active)
        evaluate_rows("initial", unit_to_natural(lhs, settings.bounds), settings.replicates)
        status, solution, evidence, model = "budget_exhausted", None, {}, None
        while True:
            # Runs whose contacts collapsed (spheres sinking into each other) mark the physical
            # ceiling of the cohesion: candidates at or above it are dropped, never pushed.
            ceiling = cohesion_ceiling(runs, settings.bounds)
            candidates = all_candidates[all_candidates[:, K_INDEX] < ceiling]
            data = group_points(runs, settings.bounds)
            noise_var = data.pooled_var
            if len(data.labels) < 4 or not math.isfinite(noise_var) or not len(candidates):
                if settings.max_runs - len(runs) >= settings.replicates * 2 and len(candidates):
                    extra = embed(qmc.LatinHypercube(d=n_active, seed=settings.seed + len(runs))
                                  .random(2), active)
                    extra[:, K_INDEX] *= ceiling  # inside the feasible part of the box
                    evaluate_rows("initial", unit_to_natural(extra, settings.bounds), settings.replicates)
                    continue
                write_outputs(out, runs, {"status": "failed", "target_deg": target,
                                           "tolerance_pct": settings.tolerance_pct})
                raise StatsError(f"only {len(data.labels)} design points with successful repose runs; "
                                 f"cannot fit a surrogate (see {out}/runs.csv for the failures)")
            model = Surrogate(data.x, data.mean, noise_var / data.n, settings.seed)
            mean, sd = model.predict(candidates)
            noise_sd = math.sqrt(noise_var)
            needed = replicates_needed(noise_sd, tol, settings.confidence)
            evidence = {"max_upper_bound_deg": float(np.max(mean + 2 * sd)),
                        "min_lower_bound_deg": float(np.min(mean - 2 * sd)),
                        "max_predicted_deg": float(np.max(mean)),
                        "best_point_mean_deg": float(data.mean[np.argmin(np.abs(data.mean - target))]),
                        "max_point_mean_deg": float(np.max(data.mean)),
                        "noise_sd_deg": noise_sd, "lack_of_fit_sd_deg": model.white_sd,
                        "runs_to_confirm_min": needed,
                        "cohesion_ceiling": float(settings.bounds["cohesion_energy_density"][0] + ceiling
                                                  * np.diff(settings.bounds["cohesion_energy_density"])[0])}
            history.append({"runs": len(runs), "points": len(data.labels), **evidence})
            too_low = evidence["max_upper_bound_deg"] < target - tol
            if too_low or evidence["min_lower_bound_deg"] > target + tol:
                # a GP fitted to a few points is overconfident far from them: before saying
                # "unreachable", measure where it puts the best chance (the most favourable
                # optimistic bound), at most one such probe per searched factor
                pick = int(np.argmax(mean + 2 * sd) if too_low else np.argmin(mean - 2 * sd))
                probe = unit_to_natural(candidates[pick], settings.bounds)[0]
                if probe not in probed and len(probed) < max(2, n_active) \
                        and settings.max_runs - len(runs) >= settings.replicates:
                    probed.append(probe)
                    evaluate_rows("probe", [probe], settings.replicates)
                    continue
                status = "target_unreachable"
                best = int(np.argmin(np.abs(mean - target)))
                solution = {"params": unit_to_natural(candidates[best], settings.bounds)[0],
                            "predicted": float(mean[best]), "predicted_sd": float(sd[best])}
                break
            remaining = settings.max_runs - len(runs)
            # give up only if even an optimistic scatter (the sd's one-sided 90 % lower bound:
            # a few replicated points estimate it poorly) needs more runs than are left
            dof = int(np.maximum(data.n - 1, 0).sum())
            optimistic = noise_sd * math.sqrt(dof / chi2.ppf(0.90, dof)) if dof else noise_sd
            if needed is not None and (replicates_needed(optimistic, tol, settings.confidence)
                                       or needed) > remaining:
                status = "noise_limited"
                best = int(np.argmin(np.abs(mean - target) + sd))
                solution = {"params": unit_to_natural(candidates[best], settings.bounds)[0],
                            "predicted": float(mean[best]), "predicted_sd": float(sd[best])}
                break
            close = np.abs(mean - target) <= tol / 2
            sure = close & (sd <= tol / 2)
            explored = len(runs) >= settings.exploration_budget
            if sure.any() or (explored and close.any()):
                pool = sure if sure.any() else close
                pick = int(np.flatnonzero(pool)[np.argmin(sd[pool])])
                record = verify(model, candidates[pick], (float(mean[pick]), float(sd[pick])), ceiling,
                                needed)
                # the surrogate's word at the line's answer, not at the candidate it started from
                solution = {"params": record["params"], "predicted": record["predicted_at_solution"][0],
                            "predicted_sd": record["predicted_at_solution"][1]}
                if record["outcome"] == "confirmed":
                    status = "verified"
                    break
                if record["outcome"] == "no_budget":  # not one verification chunk left
                    break
                # a line's mean at its crossing is the target by construction: only its interval
                # counts, so a verification the budget ends undecided is no result ("budget_exhausted")
                if record["outcome"] == "inconclusive" \
                        and settings.max_runs - len(runs) < 3 * max(2, math.ceil(settings.min_verify_chunk / 3)):
                    break
                continue  # rejected, futile, capped: the runs are data now
            if remaining < settings.batch_size * settings.replicates:
                break
            batch = propose_batch(model, candidates, settings, noise_var)
            evaluate_rows("batch", unit_to_natural(batch, settings.bounds), settings.replicates)

        family = credible_family(runs, settings, cohesion_ceiling(runs, settings.bounds))
        verification = verifications[-1] if verifications else None
        by_stage: dict[str, int] = {}
        for r in runs:
            by_stage[r["stage"]] = by_stage.get(r["stage"], 0) + 1
        summary = {
            "strategy": "sequential", "status": status, "target_deg": target,
            "tolerance_pct": settings.tolerance_pct, "solution": solution, "verification": verification,
            "verifications": verifications,
            "family": family,
            "evidence": evidence, "history": history,
            "runs": {"total": len(runs), "failed": sum(1 for r in runs if r.get("status") != "ok"),
                     "reused": sum(1 for r in runs if r.get("cached")), "by_stage": by_stage},
            "wall_s": round(time.monotonic() - start, 1),
            "settings": {k: v for k, v in settings.__dict__.items() if k != "bounds"},
            "bounds": {f: list(settings.bounds[f]) for f in FACTORS},
            "fixed": {f: settings.bounds[f][0] for f, on in zip(FACTORS, active, strict=True) if not on},
            "replicates_needed_for_tolerance": evidence.get("runs_to_confirm_min"),
            "warnings": [],
        }
        noise = evidence.get("noise_sd_deg", math.nan)
        if status == "verified":
            summary["calibrated"] = {f"{pair}.{f}": v for f, v in solution["params"].items()}
        elif status == "noise_limited":
            summary["message"] = (
                f"the run-to-run scatter of the angle ({noise:.1f}° sd, pooled over the replicated "
                f"points) is too large for the budget: confirming a mean within ±{tol:.2f}° at "
                f"{settings.confidence:.0%} needs at least {evidence['runs_to_confirm_min']} runs at one "
                f"point, and {settings.max_runs - len(runs)} of --max-runs {settings.max_runs} are left. "
                "The proposed solution and the consistent family stand as estimates; raise --max-runs "
                f"(runs cost ~{mean_wall(runs):.2g} s here) or --tolerance, or reduce the test's noise"
                + edge_note(solution, settings.bounds, evidence, target))
        elif status == "target_unreachable":
            summary["message"] = (
                f"target {target}° is out of reach inside the factor box: the surrogate's "
                f"optimistic bound (mean + 2 sd) peaks at {evidence['max_upper_bound_deg']:.1f}° and the "
                f"largest point mean is {evidence['max_point_mean_deg']:.1f}° (box: "
                + ", ".join(f"{f} {lo:g}–{hi:g}" for f, (lo, hi) in settings.bounds.items()) + ")")
        elif status == "budget_exhausted":
            summary["message"] = (f"--max-runs {settings.max_runs} spent before a verification confirmed "
                                  "the target" + _undecided_note(verification, tol) + "; rerun with a larger "
                                  "budget (finished runs are reused)")
        write_outputs(out, runs, summary)
    return summary


def run_sequential_repose(case, out: Path, runner_settings, *, executor, progress: bool = True,
                          seed: int = 0, max_runs: int | None = None, tolerance_pct: float = 2.0,
                          n_initial: int | None = None, replicates: int | None = None,
                          target_sd: float = 0.0) -> dict:
    """``cotcal calibrate repose --strategy sequential``: the loop above on real LIGGGHTS runs.

    Factor box and target come from the case's ``[tests.repose]`` (the same box the paper
    strategy uses; a factor with LOW = HIGH is held fixed), budget and replicates from its
    ``sequential_max_runs`` / ``sequential_replicates`` unless given; runs go through the
    resumable point store in ``out/runs``.
    """
    from cotcal.calibrate.evaluator import LiggghtsEvaluator
    from cotcal.calibrate.sequential_plan import exploration_runs, start_design
    from cotcal.vtests import repose

    test = repose.test_config(case)
    max_runs = max_runs or test.sequential_max_runs
    replicates = replicates or test.sequential_replicates
    bounds = {f: tuple(getattr(test.factors, f)) for f in FACTORS}
    n_searched = len(FACTORS) - len(test.factors.fixed())
    repose.check_cohesion(case, list(bounds["cohesion_energy_density"]), test, "cohesion range")
    workers = max(1, getattr(executor, "workers", 1))
    settings = SequentialSettings(
        target=test.target_angle_deg, bounds=bounds, tolerance_pct=tolerance_pct,
        n_initial=(n_initial := n_initial or start_design(n_searched, max_runs, replicates)),
        explore_runs=exploration_runs(max_runs, n_initial * replicates),
        replicates=replicates, batch_size=2,
        # verification chunks: half what a confirmation needs at the measured scatter, at least
        # one run per worker twice over, at most 10 per worker (hundreds are needed at ~15° sd)
        verify_chunk=max(20, 10 * workers), min_verify_chunk=max(4, 2 * workers),
        confidence=test.confidence,
        max_runs=max_runs, seed=seed, target_sd=target_sd)
    evaluate = LiggghtsEvaluator(case, Path(out), runner_settings, executor, progress=progress,
                                 progress_lines=False)
    loop = LoopProgress(evaluate, Path(out), max_runs, progress)
    summary = run_sequential(Path(out), loop, settings, pair=f"{test.material}-{test.material}")
    loop.close(summary["status"])
    return add_case_outputs(case, Path(out), summary)


def add_case_outputs(case, out: Path, summary: dict) -> dict:
    """The paper strategy's output contract on top of the loop's: case provenance, report rows
    (``cotcal report`` shows them as the "repose test (sequential strategy)" section) and
    ``material-card.json``."""
    from cotcal import __version__
    from cotcal.calibrate.card import repose_card
    from cotcal.config import case_hash, case_path

    ver = summary.get("verification") or {}
    ev = summary.get("evidence") or {}
    calibrated = summary["status"] == "verified"
    params = (summary.get("solution") or {}).get("params")
    status = {"verified": "calibrated"}.get(
        summary["status"], f"not_calibrated ({summary['status']})")
    verification = {"mean_deg": ver.get("mean"), "sd_deg": ver.get("sd"), "ci_deg": ver.get("ci_deg"),
                    "confidence": ver.get("confidence"), "n_ok": ver.get("n"),
                    "rel_error_pct": ver.get("rel_error_pct"), "tolerance_pct": summary["tolerance_pct"],
                    "outcome": ver.get("outcome")} if ver else None
    card = repose_card(case, params if calibrated or params else None, status, verification,
                       strategy="sequential")
    card["credible_range_5_95"] = summary["family"]["credible_range_5_95"]
    card["identified"] = summary["family"].get("identified", {})
    card["credible_range_rule"] = summary["family"].get("rule")
    write_json_atomic(out / "material-card.json", json.loads(json.dumps(card, default=float)))
    summary.update({
        "test": "repose", "cotcal_version": __version__, "case": case_path(case),
        "case_name": case.case.name, "case_hash": case_hash(case), "out_dir": str(out),
        "material_card": "material-card.json",
        "report_rows": {
            "strategy": "sequential (GP surrogate + sequential verification)",
            "status": summary["status"], "target [°]": summary["target_deg"],
            "tolerance [%]": summary["tolerance_pct"],
            "LIGGGHTS runs (by stage)": summary["runs"].get("by_stage"),
            "replicate scatter (pooled sd) [°]": ev.get("noise_sd_deg"),
            "runs a confirmation needs at least": ev.get("runs_to_confirm_min"),
            "solution": params,
            "verification mean [°]": ver.get("mean"), "verification CI [°]": ver.get("ci_deg"),
            "verification runs": ver.get("n"), "verification outcome": ver.get("outcome"),
            "verification: runs predicted after its first look (N*)": ver.get("predicted_runs"),
            "credible range per factor (5–95 %)": {
                f: range_text(summary["family"], f) for f in summary["family"]["credible_range_5_95"]},
            "emulator check (LOO z RMS, variance scale)": emulator_text(summary["family"]),
        },
    })
    write_json_atomic(out / "summary.json", json.loads(json.dumps(summary, default=float)))
    return summary


def print_summary(summary: dict, echo) -> None:
    """Human-readable lines of a sequential campaign."""
    runs = summary["runs"]
    stages = ", ".join(f"{k} {v}" for k, v in runs.get("by_stage", {}).items())
    echo(f"sequential calibration: {summary['status']} after {runs['total']} LIGGGHTS runs "
         f"({stages}; {runs['failed']} failed, {runs['reused']} reused), {summary['wall_s']} s")
    if summary.get("solution"):
        params = ", ".join(f"{k} = {v:.4g}" for k, v in summary["solution"]["params"].items())
        echo(f"  proposed: {params} (predicted {summary['solution']['predicted']:.2f} "
             f"± {summary['solution']['predicted_sd']:.2f}°)")
    for ver in summary.get("verifications", []):
        lo, hi = ver["ci_deg"]
        echo(f"  verification ({ver['outcome']}): {ver['mean']:.2f}° over {ver['n']} runs, "
             f"{ver['confidence']:.0%} CI {lo:.2f}–{hi:.2f}° (error {ver['rel_error_pct']:.2f} %, "
             f"target {summary['target_deg']}° ± {summary['tolerance_pct']} %)")
        if ver.get("method") == "local line" and ver.get("levels"):
            lof = ver.get("lack_of_fit") or {}
            means = [level["mean"] for level in ver["levels"]]
            echo(f"    a line over {len(ver['levels'])} levels (means {min(means):.2f}–{max(means):.2f}°, "
                 f"{ver['moves']} moves), answer where it crosses the target, s = {ver['s_star']:+.2f} "
                 f"steps (the mean there is the line's, the interval the regression's); N* predicted "
                 f"after the first look: {_count(ver.get('predicted_runs'))}; lack of fit p = "
                 f"{_count(lof.get('p'), '.3g')}")
    fam = summary["family"]
    echo(f"  parameter sets not ruled out (±{summary['tolerance_pct']} % band, implausibility <= 3): "
         f"{fam['n_consistent']} of {fam['n_candidates']} candidates; 90 % ranges (5–95 %):")
    for name in fam["credible_range_5_95"]:
        echo(f"    {name}: {range_text(fam, name)}")
    if fam.get("emulator_check"):
        echo(f"  emulator check: {emulator_text(fam)}")
    ev = summary["evidence"]
    echo(f"  replicate scatter: {ev.get('noise_sd_deg', float('nan')):.2f}° sd (pooled); a "
         f"±{summary['tolerance_pct']} % confirmation needs ≥ {ev.get('runs_to_confirm_min')} runs at one point")
    for warning in summary.get("warnings", []):
        echo(f"  warning: {warning}")
    if summary.get("message"):
        echo(f"  {summary['message']}")


def _count(value, spec: str = ".0f") -> str:
    return format(value, spec) if isinstance(value, int | float) and math.isfinite(value) else "–"


def _undecided_note(verification: dict | None, tol: float) -> str:
    """': the last line's interval …, it needs ≈ N runs in all' for a verification left undecided."""
    if not verification or verification.get("outcome") != "inconclusive" \
            or not math.isfinite(verification.get("mean", math.nan)):
        return ""
    lo, hi = verification["ci_deg"]
    need = verification.get("predicted_runs_final", math.nan)
    return (f": the last verification's {verification['confidence']:.0%} interval was {lo:.2f}–{hi:.2f}° "
            f"after {verification['n']} runs (sd {verification['sd']:.1f}°), wider than ±{tol:.2f}°; at that "
            f"sd and its crossing {verification['s_star']:+.2f} steps from the line's start it needs "
            f"≈ {_count(need)} runs in all")
