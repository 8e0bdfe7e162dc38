"""The sequential strategy on a vector of responses: a calibration declared in the case file
(``[calibration.<name>]``, :mod:`cotcal.config.calibration`), run by ``cotcal calibrate case``.

The loop of :mod:`cotcal.calibrate.sequential`, with one surrogate per target:

1. a scaled Latin hypercube of ``n_initial`` points over the factor box, ``replicates`` seeds each;
   a design point runs once in every test the targets name (one *evaluation*; ``max_runs``
   counts evaluations);
2. one GP per target on its point means (stochastic kriging, each mean with noise σ²_k/n);
   batches minimise the largest normalised lower confidence bound over targets,
   max_k (|μ_k − T_k| − κσ_k) / tol_k, with kriging-believer fantasies;
3. when a candidate has every |μ_k − T_k| <= tol_k/2 and every σ_k <= tol_k/2 (or the exploration
   budget is spent and one has the first), a *point verification*: replicated runs there, looked
   at after ``verify_chunk`` runs and then at the count the measured scatter says every interval
   needs (:func:`cotcal.calibrate.multi_family.verification_look`, at most :data:`MAX_LOOKS`
   looks); confirmed when every target's interval lies inside its band. Its runs join the data as
   one precise point;
4. ``target_unreachable`` when no candidate has every target within tolerance at two emulator sd
   (after measuring the most favourable candidate, at most max(2, factors) such probes);
   ``noise_limited`` when a confirmation needs more evaluations than are left.

Reported: the solution, the family consistent with every target and each target's own
(:func:`cotcal.calibrate.multi_family.family_of`), identification per factor, every
verification. The single-response repose path (line verification) is not this module.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cotcal.calibrate.family import DENSER
from cotcal.calibrate.multi_family import family_of, fit_target, verification_look
from cotcal.calibrate.sequential import SEED_OFFSET, SEED_STRIDE, check_budget
from cotcal.calibrate.surrogate import Surrogate
from cotcal.calibrate.targets import FactorSpace, TargetSpec, group_target
from cotcal.calibrate.verification import replicates_needed
from cotcal.errors import StatsError
from cotcal.workspace import CampaignLock, write_json_atomic

# Seed indices: SEED_OFFSET + SEED_STRIDE per campaign seed, the block of the repose sequential
# strategy (another campaign: sharing seeds with it is harmless), disjoint from ``cotcal
# simulate``'s (1 500 000 …, a twin's truth). Not higher: a repose run's seed window must stay
# below 2^31 (:data:`cotcal.simulate.SEED_OFFSET`).
#: A verification looks at its data at most this often (each look is a chance of a false
#: confirmation; few looks keep that near the stated level).
MAX_LOOKS = 4


@dataclass(frozen=True)
class MultiSettings:
    space: FactorSpace
    targets: tuple[TargetSpec, ...]
    replicates: int = 3
    max_runs: int = 200
    n_initial: int = 10
    batch_size: int = 2
    verify_chunk: int = 6
    max_verify: int = 300
    confidence: float = 0.95
    seed: int = 0
    kappa: float = 1.0
    n_candidates: int = 2048

    @property
    def exploration_budget(self) -> int:
        return max(self.max_runs // 3, self.n_initial * self.replicates)


def run_multi(out: Path, evaluate, settings: MultiSettings) -> dict:
    """Run the loop in ``out`` (resumable: every run goes through the point store)."""
    from scipy.stats import qmc

    space, targets = settings.space, list(settings.targets)
    d = len(space.keys)
    check_budget(settings.seed, settings.max_runs, settings.n_initial, settings.replicates,
                 budget_name="max_runs", start_names="replicates / n_initial")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = candidates = qmc.Sobol(d=d, seed=settings.seed + 1).random(settings.n_candidates)
    runs: list[dict] = []
    verifications: list[dict] = []
    history: list[dict] = []
    next_seed = SEED_OFFSET + SEED_STRIDE * settings.seed
    start = time.monotonic()

    def left() -> int:
        return settings.max_runs - len(runs)

    def evaluate_points(stage: str, params: list[dict], copies: int, label: str | None = None) -> list[dict]:
        nonlocal next_seed
        rows = []
        for i, p in enumerate(params):
            point = label or f"{stage}-{len({r['point'] for r in runs}) + i}"
            for _ in range(copies):
                rows.append({**p, "stage": stage, "point": point, "replicate": next_seed})
                next_seed += 1
        done = evaluate(stage, rows)
        runs.extend(done)
        return done

    def fits_now() -> list:
        return [fit_target(group_target(runs, space, t.name), settings.seed) for t in targets]

    def verify(u: np.ndarray, predicted: dict) -> dict:
        label = f"verify-{len(verifications)}"
        params = space.to_natural(u)[0]
        request, looks, look = settings.verify_chunk, 0, None
        while True:
            add = min(request, left(), settings.max_verify - sum(1 for r in runs if r["point"] == label))
            if add <= 0:
                outcome = "no_budget" if look is None else "inconclusive"
                break
            evaluate_points("verify", [params], add, label)
            looks += 1
            mine = [r for r in runs if r["point"] == label]
            look = verification_look([np.array([r[t.name] for r in mine if math.isfinite(r[t.name])])
                                      for t in targets], targets, settings.confidence)
            if look["outcome"] != "continue":
                outcome = look["outcome"]
                break
            need = look["runs_needed"]
            if need is None or need > settings.max_verify:
                outcome = "futile"  # a mean outside its band, or more runs than one may take
                break
            if need - len(mine) > left():
                outcome = "inconclusive"  # the budget ends before the runs it needs
                break
            if looks >= MAX_LOOKS:
                outcome = "inconclusive"
                break
            request = max(2, need - len(mine))
        mine = [r for r in runs if r["point"] == label]
        record = {"method": "point", "point": label, "params": params, "outcome": outcome,
                  "n": len(mine), "looks": looks, "confidence": settings.confidence,
                  "predicted": predicted, "targets": (look or {}).get("targets", {}),
                  "runs_needed": (look or {}).get("runs_needed"), "runs_so_far": len(runs)}
        verifications.append(record)
        return record

    status, solution, evidence = "budget_exhausted", None, {}
    probed: list[dict] = []
    with CampaignLock(out):
        lhs = qmc.LatinHypercube(d=d, seed=settings.seed).random(settings.n_initial)
        evaluate_points("initial", space.to_natural(lhs), settings.replicates)
        while True:
            data = [group_target(runs, space, t.name) for t in targets]
            if any(len(g.labels) < 4 or not math.isfinite(g.pooled_var) for g in data):
                if left() >= 2 * settings.replicates:
                    extra = qmc.LatinHypercube(d=d, seed=settings.seed + len(runs)).random(2)
                    evaluate_points("initial", space.to_natural(extra), settings.replicates)
                    continue
                _write(out, runs, {"status": "failed", "targets": _targets(targets)})
                short = [t.name for t, g in zip(targets, data, strict=True) if len(g.labels) < 4]
                raise StatsError(f"too few design points with successful runs for target(s) "
                                 f"{', '.join(short) or '(no replicated point)'}; cannot fit a surrogate "
                                 f"(see {out}/runs.csv for the failures)")
            models = [Surrogate(g.x, g.mean, g.pooled_var / g.n, settings.seed) for g in data]
            candidates = _refined(base, models, targets, settings.seed + len(runs))
            preds = [m.predict(candidates) for m in models]
            mean = np.array([p[0] for p in preds])
            sd = np.array([p[1] for p in preds])
            value = np.array([t.value for t in targets])[:, None]
            tol = np.array([t.tolerance for t in targets])[:, None]
            noise_sd = [math.sqrt(g.pooled_var) for g in data]
            needed = [replicates_needed(s, t.tolerance, settings.confidence)
                      for s, t in zip(noise_sd, targets, strict=True)]
            need = max(needed) if all(n is not None for n in needed) else None
            excess = np.maximum(np.abs(mean - value) - tol, 0) / np.maximum(sd, 1e-12)
            optimistic = excess.max(axis=0)  # the worst target's distance, in its own sd
            best = int(np.argmin(optimistic))
            evidence = {"targets": {t.name: {
                "noise_sd": noise_sd[k], "lack_of_fit_sd": models[k].white_sd,
                "best_point_mean": float(data[k].mean[np.argmin(np.abs(data[k].mean - t.value))]),
                "min_point_mean": float(data[k].mean.min()), "max_point_mean": float(data[k].mean.max()),
                "runs_to_confirm_min": needed[k]} for k, t in enumerate(targets)},
                "min_worst_target_sd_distance": float(optimistic[best]), "runs_to_confirm_min": need}
            history.append({"runs": len(runs), "points": len(data[0].labels),
                            "min_worst_target_sd_distance": float(optimistic[best])})
            if optimistic[best] > 2:
                probe = space.to_natural(candidates[best])[0]
                if probe not in probed and len(probed) < max(2, d) and left() >= settings.replicates:
                    probed.append(probe)
                    evaluate_points("probe", [probe], settings.replicates)
                    continue
                status = "target_unreachable"
                solution = _solution(space, candidates[best], targets, mean[:, best], sd[:, best])
                break
            # give up only if even an optimistic scatter (the sd's one-sided 90 % lower bound: a
            # few replicated points estimate it poorly) needs more evaluations than are left
            hopeful = [replicates_needed(_optimistic_sd(g), t.tolerance, settings.confidence)
                       for g, t in zip(data, targets, strict=True)]
            if need is not None and all(h is not None for h in hopeful) and max(hopeful) > left():
                status = "noise_limited"
                # the estimate: deepest inside every band and surest of it (as a verification picks)
                est = int(np.argmin(((np.abs(mean - value) + sd) / tol).max(axis=0)))
                solution = _solution(space, candidates[est], targets, mean[:, est], sd[:, est])
                break
            close = np.all(np.abs(mean - value) <= tol / 2, axis=0)
            sure = close & np.all(sd <= tol / 2, axis=0)
            if sure.any() or (len(runs) >= settings.exploration_budget and close.any()):
                pool = np.flatnonzero(sure if sure.any() else close)
                # the candidate deepest inside every band and surest of it: a verification at a
                # band's edge cannot confirm (its interval straddles the edge)
                pick = int(pool[np.argmin(((np.abs(mean[:, pool] - value) + sd[:, pool]) / tol).max(axis=0))])
                solution = _solution(space, candidates[pick], targets, mean[:, pick], sd[:, pick])
                record = verify(candidates[pick], solution["predicted"])
                if record["outcome"] == "confirmed":
                    status = "verified"
                    break
                if record["outcome"] in ("no_budget", "inconclusive") and left() < settings.verify_chunk:
                    break
                continue  # rejected, futile: its runs are data now
            if left() < settings.batch_size * settings.replicates:
                break
            batch = _propose(models, candidates, targets, settings, [g.pooled_var for g in data])
            evaluate_points("batch", space.to_natural(batch), settings.replicates)

        denser_seed = settings.seed + 2

        def denser():
            # uniform, so that the family's percentiles are those of the box, not of a cloud
            return qmc.Sobol(d=d, seed=denser_seed).random(max(settings.n_candidates * DENSER, 2**15))

        family = family_of(fits_now(), targets, base, space.to_natural, space.keys, space.bounds,
                           denser=denser)
        by_stage: dict[str, int] = {}
        for r in runs:
            by_stage[r["stage"]] = by_stage.get(r["stage"], 0) + 1
        summary = {
            "strategy": "sequential (several responses)", "status": status,
            "targets": _targets(targets), "factors": {k: list(v) for k, v in space.bounds.items()},
            "solution": solution, "verification": verifications[-1] if verifications else None,
            "verifications": verifications, "family": family, "evidence": evidence,
            "history": history,
            "runs": {"total": len(runs), "failed": sum(1 for r in runs if r.get("status") != "ok"),
                     "reused": sum(1 for r in runs if r.get("cached")), "by_stage": by_stage},
            "wall_s": round(time.monotonic() - start, 1),
            "settings": {k: v for k, v in settings.__dict__.items() if k not in ("space", "targets")},
            "warnings": [],
        }
        if status == "verified":
            # pair keys as every campaign writes them ("a-b.prop"); other case keys in full
            summary["calibrated"] = {k.removeprefix("pairs."): v for k, v in solution["params"].items()}
        summary["message"] = _message(status, summary, settings)
        _write(out, runs, summary)
    return summary


#: Local candidates: around the best few of the space-filling set, at two scales (unit cube). Where
#: several narrow bands cross, the set all targets accept can be smaller than the spacing of any
#: affordable space-filling set (two bands of 3 % of the box: ~0.1 % of it).
REFINE_CENTRES, REFINE_PER_CENTRE, REFINE_SCALES = 8, 32, (0.03, 0.008)


def _refined(base: np.ndarray, models, targets, seed: int) -> np.ndarray:
    """``base`` plus Gaussian clouds round its candidates nearest every target at once (the
    largest |μ_k − T_k| / tol_k), clipped to the box."""
    score = np.max([np.abs(m.predict(base)[0] - t.value) / t.tolerance
                    for m, t in zip(models, targets, strict=True)], axis=0)
    centres = base[np.argsort(score)[:REFINE_CENTRES]]
    rng = np.random.default_rng(seed)
    clouds = [np.clip(c + rng.normal(0, scale, (REFINE_PER_CENTRE, base.shape[1])), 0, 1)
              for c in centres for scale in REFINE_SCALES]
    return np.vstack([base, *clouds])


def _optimistic_sd(data) -> float:
    """The pooled within-point sd's one-sided 90 % lower confidence bound."""
    from scipy.stats import chi2

    dof = int(np.maximum(data.n - 1, 0).sum())
    sd = math.sqrt(data.pooled_var)
    return sd * math.sqrt(dof / chi2.ppf(0.90, dof)) if dof else sd


def _solution(space: FactorSpace, u: np.ndarray, targets, mean, sd) -> dict:
    return {"params": space.to_natural(u)[0],
            "predicted": {t.name: [float(m), float(s)] for t, m, s in zip(targets, mean, sd, strict=True)}}


def _targets(targets) -> list[dict]:
    return [{"name": t.name, "test": t.test, "response": t.response, "value": t.value,
             "tolerance": t.tolerance, "value_sd": t.value_sd, "source": t.source} for t in targets]


def _propose(models, candidates, targets, settings: MultiSettings, noise_vars) -> np.ndarray:
    """``batch_size`` points minimising max_k (|μ_k − T_k| − κσ_k) / tol_k, refitting every
    target's GP on believed values in between (kriging believer)."""
    chosen = []
    state = [(m.x.copy(), m.y.copy(), m.noise_var.copy()) for m in models]
    current = list(models)
    for _ in range(settings.batch_size):
        preds = [m.predict(candidates) for m in current]
        score = np.max([(np.abs(mu - t.value) - settings.kappa * s) / t.tolerance
                        for (mu, s), t in zip(preds, targets, strict=True)], axis=0)
        best = int(np.argmin(score))
        chosen.append(candidates[best])
        new = []
        for k, (x, y, alpha) in enumerate(state):
            state[k] = (np.vstack([x, candidates[best]]), np.append(y, preds[k][0][best]),
                        np.append(alpha, noise_vars[k] / settings.replicates))
            new.append(Surrogate(*state[k], settings.seed, kernel=models[k].gp.kernel_))
        current = new
        candidates = np.delete(candidates, best, axis=0)
    return np.array(chosen)


def _message(status: str, summary: dict, settings: MultiSettings) -> str:
    ev = summary["evidence"]
    if status == "verified":
        return ""
    if status == "target_unreachable":
        spans = "; ".join(f"{k}: point means {e['min_point_mean']:.4g} … {e['max_point_mean']:.4g}"
                          for k, e in ev.get("targets", {}).items())
        return ("no parameter set in the factor box brings every target within its tolerance: at the "
                "most favourable candidate the worst target is "
                f"{ev['min_worst_target_sd_distance']:.1f} emulator sd outside its band ({spans}); "
                "widen the factor box, add a factor, or check the targets")
    if status == "noise_limited":
        return (f"confirming every target needs ≥ {ev.get('runs_to_confirm_min')} evaluations at one "
                f"point at the measured scatter, and {settings.max_runs - summary['runs']['total']} "
                "of max_runs are left; raise max_runs or the tolerances, or reduce the tests' noise")
    return (f"max_runs = {settings.max_runs} spent before a verification confirmed every target; rerun "
            "with a larger budget (finished runs are reused)")


def _write(out: Path, runs: list[dict], summary: dict) -> None:
    import json

    import pandas as pd

    pd.DataFrame(runs).to_csv(out / "runs.csv", index=False)
    write_json_atomic(out / "summary.json", json.loads(json.dumps(summary, default=float)))
