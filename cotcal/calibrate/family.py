"""The sequential strategy's answer beyond its point: the parameter sets the evidence cannot rule
out (the *family*) and a credible range per factor, built so that a 90 % range holds the truth
about 90 % of the time (issue #23; measured by ``cotcal coverage``).

1. **Refit on every run**, verification runs included (the loop's last surrogate predates them).
   Each point mean gets its own noise variance σ²/n: σ² pooled over the ordinary design points,
   or the point's own variance once it has :data:`OWN_VARIANCE_RUNS` runs. Pooling a 400-run
   verification into the design points' σ² lets its (often smaller) scatter set theirs: a cotton
   twin's pooled sd fell from 9.3° to 8.1° after one verification, and every design mean looked
   more precise than it was.
2. **Check the emulator** (:mod:`cotcal.calibrate.emulator_check`): leave-one-out standardized
   residuals and a held-back refit; where it is overconfident its sd is scaled by c >= 1.
3. **History matching**: a candidate x is *implausible* when its predicted mean lies more than
   three standard deviations outside the accepted band,

       I(x) = max(0, |T − μ(x)| − tol) / sqrt(c²σ²_emul(x) + σ²_T),   family: I(x) <= 3,

   with σ_emul the emulator's sd of the mean angle, σ_T the target's own standard error (a twin's
   target is a mean of runs; 0 when the case gives none) and tol the accepted error. The tolerance
   is a band, not a random error: an exact emulator and target give the family |μ − T| <= tol.
   Three sd is Pukelsheim's rule (any unimodal error lies within 3 sd with >= 95 %), the usual
   history-matching cut-off.
4. **Ranges**: 5–95 % of the family per factor (the 90 % range), a percentile grid (for rank
   checks) and *identified* = range <= :data:`IDENTIFIED_MAX_FRACTION` of the factor's box.
   A small family is re-sampled on a denser candidate set first: a dozen members would print a
   narrow range for a factor the data do not inform.
"""

from __future__ import annotations

import math

import numpy as np

from cotcal.calibrate.evaluator import FACTORS
from cotcal.calibrate.surrogate import K_INDEX, Surrogate, active_factors, embed, group_points, unit_to_natural

#: A factor whose 90 % range covers more than this share of its box is "not identified".
IDENTIFIED_MAX_FRACTION = 0.7
IMPLAUSIBILITY_CUTOFF = 3.0
#: A point with this many runs estimates its own scatter to ±13 % (sd of a sd: 1/sqrt(2(n−1))).
OWN_VARIANCE_RUNS = 30
#: Below this many members the family is re-sampled on a candidate set this many times denser.
MIN_MEMBERS, DENSER = 200, 8
QUANTILE_LEVELS = np.linspace(0, 100, 21)
RULE = (f"family: I(x) = max(0, |T − μ(x)| − tol) / sqrt(c²σ_emul² + σ_T²) <= {IMPLAUSIBILITY_CUTOFF:g}; "
        f"range: 5–95 % of the family (90 %); identified: range <= {IDENTIFIED_MAX_FRACTION:.0%} of the box")


def point_noise_var(data) -> np.ndarray:
    """Noise variance of each point mean (deg²): σ²/n with σ² pooled over the points with fewer
    than :data:`OWN_VARIANCE_RUNS` runs, the point's own variance at or above it."""
    own = data.n >= OWN_VARIANCE_RUNS
    dof = np.maximum(data.n - 1, 0) * ~own
    pooled = float(np.sum(dof * np.nan_to_num(data.var)) / dof.sum()) if dof.sum() else data.pooled_var
    return np.where(own, np.nan_to_num(data.var, nan=pooled), pooled) / data.n


def fit_all(runs: list[dict], bounds, seed: int) -> Surrogate | None:
    """The surrogate refit on every successful run (None below 4 points or without replicates)."""
    data = group_points(runs, bounds)
    if len(data.labels) < 4 or not math.isfinite(data.pooled_var):
        return None
    return Surrogate(data.x, data.mean, point_noise_var(data), seed)


def implausibility(mean, sd_emul, target: float, tol: float, target_sd: float) -> np.ndarray:
    """History-matching implausibility with the tolerance as a band (module docstring)."""
    excess = np.maximum(np.abs(np.asarray(mean) - target) - tol, 0.0)
    return excess / np.sqrt(np.asarray(sd_emul) ** 2 + target_sd**2 + 1e-12)


def candidate_set(settings, n: int, ceiling: float, seed_shift: int = 0) -> np.ndarray:
    """Sobol candidates over the searched factors below the cohesion ceiling (unit cube)."""
    from scipy.stats import qmc

    active = active_factors(settings.bounds)
    c = embed(qmc.Sobol(d=int(active.sum()), seed=settings.seed + 1 + seed_shift).random(n), active)
    return c[c[:, K_INDEX] < ceiling]


def checked_fit(runs: list[dict], settings) -> tuple[Surrogate, dict] | None:
    """The refit surrogate and its emulator check (None when no surrogate can be fitted)."""
    from cotcal.calibrate.emulator_check import check_emulator

    model = fit_all(runs, settings.bounds, settings.seed)
    return (model, check_emulator(model, settings.seed)) if model is not None else None


def credible_family(runs: list[dict], settings, ceiling: float, fit=None) -> dict:
    """``summary["family"]`` of the sequential strategy (module docstring); empty ranges when no
    surrogate can be fitted. ``fit``: a :func:`checked_fit` of these runs, if already made."""
    empty = {"n_candidates": int(settings.n_candidates), "n_consistent": 0, "credible_range_5_95": {},
             "level": 0.90, "rule": RULE, "examples": []}
    fit = fit or checked_fit(runs, settings)
    if fit is None:
        return empty
    model, check = fit
    scale = check["variance_scale"]
    target, tol = settings.target, settings.tolerance_deg
    target_sd = float(getattr(settings, "target_sd", 0.0) or 0.0)

    def members(candidates):
        mean, sd = model.predict(candidates)
        keep = implausibility(mean, scale * sd, target, tol, target_sd) <= IMPLAUSIBILITY_CUTOFF
        return candidates[keep], len(candidates)

    family, n_tried = members(candidate_set(settings, settings.n_candidates, ceiling))
    if len(family) < MIN_MEMBERS:
        family, n_tried = members(candidate_set(settings, settings.n_candidates * DENSER, ceiling, 1))
    active = active_factors(settings.bounds)
    natural = np.array([[p[f] for f in FACTORS] for p in unit_to_natural(family, settings.bounds)]) \
        if len(family) else np.empty((0, len(FACTORS)))
    out = {**empty, "n_candidates": int(n_tried), "n_consistent": int(len(family)),
           "target_sd_deg": target_sd, "tolerance_deg": tol, "emulator_check": check,
           "variance_scale": scale}
    if not len(natural):
        return out
    ranges, fractions, identified, quantiles = {}, {}, {}, {}
    for i, f in enumerate(FACTORS):
        lo, hi = (float(v) for v in np.percentile(natural[:, i], [5, 95]))
        ranges[f] = [lo, hi]
        quantiles[f] = [float(v) for v in np.percentile(natural[:, i], QUANTILE_LEVELS)]
        width = settings.bounds[f][1] - settings.bounds[f][0]
        if active[i]:
            fractions[f] = (hi - lo) / width
            identified[f] = bool(fractions[f] <= IDENTIFIED_MAX_FRACTION)
    out.update(credible_range_5_95=ranges, range_fraction_of_box=fractions, identified=identified,
               quantiles=quantiles,
               examples=[dict(zip(FACTORS, row, strict=True)) for row in natural[:10].tolist()])
    return out


def predict_at(fit: tuple[Surrogate, dict], settings, point: dict) -> dict:
    """A :func:`checked_fit`'s mean and variance-scaled sd at one natural-unit parameter set."""
    from cotcal.calibrate.surrogate import natural_to_unit

    model, check = fit
    mean, sd = model.predict(natural_to_unit([point], settings.bounds))
    scale = check["variance_scale"]
    return {"mean_deg": float(mean[0]), "sd_deg": float(scale * sd[0]), "variance_scale": scale}


def range_text(family: dict, factor: str) -> str:
    """'lo … hi', with 'not identified' when the range covers most of the box: a printed range
    never looks narrow for a factor the data do not inform."""
    lo, hi = family["credible_range_5_95"][factor]
    fraction = (family.get("range_fraction_of_box") or {}).get(factor)
    if fraction is None:
        return f"{lo:.4g} … {hi:.4g}" + (" (fixed)" if lo == hi else "")
    if not family["identified"][factor]:
        return (f"not identified ({lo:.4g} … {hi:.4g} covers {fraction:.0%} of the box, "
                f"> {IDENTIFIED_MAX_FRACTION:.0%})")
    return f"{lo:.4g} … {hi:.4g} ({fraction:.0%} of the box)"


def emulator_text(family: dict) -> str:
    check = family.get("emulator_check") or {}
    if not check:
        return "none (no surrogate)"
    text = (f"leave-one-out z RMS {check['loo_z_rms']:.2f} over {check['n_points']} points, "
            f"{check['loo_coverage_90']:.0%} inside their 90 % intervals; variance scale "
            f"{check['variance_scale']:.2f}")
    if not check["trusted"]:
        text += " (overconfident by that factor at its own data: do not trust its ranges)"
    return text
