"""Several responses at once: the family of parameter sets consistent with *all* targets, the
identification of each factor, and the verification's verdict at a point (pure functions on
arrays; the loop is :mod:`cotcal.calibrate.multi`).

**Family** (history matching, as :mod:`cotcal.calibrate.family` does for one response): each
target k has its own surrogate (a GP on the point means, each mean with its own noise σ²/n) and its
own emulator check (leave-one-out; the emulator sd is scaled by c_k >= 1 where it is
overconfident). A candidate x is implausible for target k when

    I_k(x) = max(0, |T_k − μ_k(x)| − tol_k) / sqrt(c_k² σ²_k(x) + σ²_T,k)

exceeds 3, and the family is {x : max_k I_k(x) <= 3}: a set no target rules out. Each target's
own family is reported beside it, so what the second response adds is visible.

**Identification**: per factor, the 5–95 % range of the family; "not identified" when it covers
more than :data:`~cotcal.calibrate.family.IDENTIFIED_MAX_FRACTION` of the factor's box.

**Verification at a point** (:func:`verification_look`): replicated runs at one parameter set;
each target's two-sided t interval at the stated confidence must lie inside its band
value ± tolerance. The claim "every response is within its tolerance" is the intersection of the
per-target claims, so by the intersection–union principle the per-target tests at level α make a
level-α test of the whole claim (no Bonferroni split is needed; Berger 1982). A target whose
interval lies wholly outside its band rejects the point.
"""

from __future__ import annotations

import math

import numpy as np

from cotcal.calibrate.family import (
    IDENTIFIED_MAX_FRACTION,
    IMPLAUSIBILITY_CUTOFF,
    MIN_MEMBERS,
    QUANTILE_LEVELS,
    implausibility,
    point_noise_var,
)
from cotcal.calibrate.surrogate import Surrogate
from cotcal.calibrate.verification import confidence_interval, replicates_needed

RULE = (f"family: max over targets of I_k(x) = max(0, |T_k − μ_k(x)| − tol_k) / sqrt(c_k²σ_k² + "
        f"σ_T,k²) <= {IMPLAUSIBILITY_CUTOFF:g}; range: 5–95 % of the family (90 %); identified: range "
        f"<= {IDENTIFIED_MAX_FRACTION:.0%} of the box")


def joint_implausibility(means: np.ndarray, sds: np.ndarray, values, tolerances, value_sds) -> np.ndarray:
    """max_k I_k over targets. ``means``, ``sds``: (n_targets, n_candidates); the others
    (n_targets,). Returns (n_candidates,)."""
    per = np.array([implausibility(m, s, v, t, vs) for m, s, v, t, vs
                    in zip(means, sds, values, tolerances, value_sds, strict=True)])
    return per.max(axis=0)


def factor_ranges(members: np.ndarray, keys, bounds) -> dict:
    """5–95 % range, share of the box, identified and a percentile grid per factor of the family
    ``members`` ((n, n_factors), natural units)."""
    ranges, fractions, identified, quantiles = {}, {}, {}, {}
    for i, key in enumerate(keys):
        lo, hi = (float(v) for v in np.percentile(members[:, i], [5, 95]))
        ranges[key] = [lo, hi]
        quantiles[key] = [float(v) for v in np.percentile(members[:, i], QUANTILE_LEVELS)]
        fractions[key] = (hi - lo) / (bounds[key][1] - bounds[key][0])
        identified[key] = bool(fractions[key] <= IDENTIFIED_MAX_FRACTION)
    return {"credible_range_5_95": ranges, "range_fraction_of_box": fractions,
            "identified": identified, "quantiles": quantiles}


def fit_target(data, seed: int):
    """(surrogate, emulator check) of one target's point data, None below 4 points or without a
    replicated point."""
    from cotcal.calibrate.emulator_check import check_emulator

    if len(data.labels) < 4 or not math.isfinite(data.pooled_var):
        return None
    model = Surrogate(data.x, data.mean, point_noise_var(data), seed)
    return model, check_emulator(model, seed)


def family_of(fits: list, targets, candidates: np.ndarray, to_natural, keys, bounds,
              denser=None) -> dict:
    """``summary["family"]``: members consistent with every target, their ranges per factor, and
    each target's own family (``by_target``). ``fits``: one :func:`fit_target` per target;
    ``candidates``: unit-cube points; ``denser()``: a denser candidate set for a small family."""
    empty = {"n_candidates": int(len(candidates)), "n_consistent": 0, "credible_range_5_95": {},
             "identified": {}, "level": 0.90, "rule": RULE, "examples": [], "by_target": {}}
    if any(f is None for f in fits):
        return empty

    def scored(cands, emulator: float = 1.0, bench: float = 1.0):
        # emulator = 0: as if the surrogates were exact (infinitely many runs); bench = 0: as if
        # every target were measured exactly too; what is left is the tolerances' own family
        means, sds = [], []
        for model, check in fits:
            m, s = model.predict(cands)
            means.append(m)
            sds.append(emulator * check["variance_scale"] * s)
        per = np.array([implausibility(m, s, t.value, t.tolerance, bench * t.value_sd)
                        for m, s, t in zip(means, sds, targets, strict=True)])
        return per

    per = scored(candidates)
    if (per.max(axis=0) <= IMPLAUSIBILITY_CUTOFF).sum() < MIN_MEMBERS and denser is not None:
        candidates = denser()
        per = scored(candidates)
    keep = per.max(axis=0) <= IMPLAUSIBILITY_CUTOFF

    def natural(mask):
        rows = to_natural(candidates[mask]) if mask.any() else []
        return np.array([[r[k] for k in keys] for r in rows], float).reshape(-1, len(keys))

    out = {**empty, "n_candidates": int(len(candidates)), "n_consistent": int(keep.sum()),
           "emulator_checks": {t.name: check for t, (_, check) in zip(targets, fits, strict=True)}}
    members = natural(keep)
    if len(members):
        out.update(factor_ranges(members, keys, bounds))
        out["examples"] = [dict(zip(keys, row, strict=True)) for row in members[:10].tolist()]
    out["limit"] = family_limit(scored, candidates, natural, keys, bounds)
    for k, target in enumerate(targets):
        own = per[k] <= IMPLAUSIBILITY_CUTOFF
        alone = {"n_consistent": int(own.sum())}
        if own.any():
            alone.update(factor_ranges(natural(own), keys, bounds))
        out["by_target"][target.name] = alone
    return out


LIMIT_RULE = ("the same rule with the emulator sd set to 0 (`more_runs`: what any number of "
              "further runs could leave, the targets as measured) and with the targets' value_sd "
              "set to 0 too (`exact_targets`: the tolerances alone); the emulators' means as now")


def family_limit(scored, candidates: np.ndarray, natural, keys, bounds) -> dict:
    """How small the family could get, on the present surrogates' means: ``more_runs`` (emulator
    sd 0) and ``exact_targets`` (value_sd 0 too). A factor not identified even in ``more_runs``
    cannot be identified by more runs at these tolerances and target uncertainties: the targets
    bound the family, not the sampling."""
    out: dict = {"rule": LIMIT_RULE}
    for name, emulator, bench in (("more_runs", 0.0, 1.0), ("exact_targets", 0.0, 0.0)):
        keep = scored(candidates, emulator, bench).max(axis=0) <= IMPLAUSIBILITY_CUTOFF
        part: dict = {"n_consistent": int(keep.sum())}
        if keep.any():
            part.update(factor_ranges(natural(keep), keys, bounds))
        out[name] = part
    return out


def verification_look(values: list[np.ndarray], targets, confidence: float) -> dict:
    """The verdict after one look at a verification point. ``values[k]``: target k's successful
    runs there. Per target: n, mean, sd, the t interval, inside (interval within the band) and
    outside (interval wholly outside it); ``outcome``: confirmed (every target inside), rejected
    (some target outside), else continue; ``runs_needed``: the runs at which every interval would
    fit its band at the measured sd and mean (the largest over targets; None if some mean lies
    outside its band or an sd is undefined)."""
    per, needed = {}, []
    for y, t in zip(values, targets, strict=True):
        y = np.asarray(y, float)
        mean = float(y.mean()) if y.size else math.nan
        sd = float(y.std(ddof=1)) if y.size > 1 else math.nan
        lo, hi = confidence_interval(y, confidence) if y.size > 1 else (math.nan, math.nan)
        if y.size > 1 and sd == 0:
            lo = hi = mean
        band = (t.value - t.tolerance, t.value + t.tolerance)
        inside = bool(math.isfinite(lo) and lo >= band[0] and hi <= band[1])
        outside = bool(math.isfinite(lo) and (hi < band[0] or lo > band[1]))
        margin = t.tolerance - abs(mean - t.value)
        need = replicates_needed(sd, margin, confidence) if math.isfinite(sd) and margin > 0 else None
        needed.append(need)
        per[t.name] = {"n": int(y.size), "mean": mean, "sd": sd, "ci": [lo, hi], "band": list(band),
                       "inside": inside, "outside": outside,
                       "error": mean - t.value, "runs_needed": need}
    if per and all(p["inside"] for p in per.values()):
        outcome = "confirmed"
    elif any(p["outside"] for p in per.values()):
        outcome = "rejected"
    else:
        outcome = "continue"
    total = max(needed) if needed and all(n is not None for n in needed) else None
    return {"outcome": outcome, "targets": per, "runs_needed": total}
