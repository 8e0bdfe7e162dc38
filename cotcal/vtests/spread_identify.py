"""The spread protocol's one identified machine unknown (``[tests.spread.identification]``).

It is identified on ONE condition from replicated runs at a few levels: the least-squares line
of η on the level (a line is monotone; its slope must be resolved, 95 % interval excluding 0),
its inverse at the bench's η, and the calibration interval of that inverse (the values whose
95 % confidence band of the line holds the bench's η: Fieller's interval). The value is rounded
to ``RESOLUTION`` so that a resumed campaign finds the same predicted runs. A line that
resolves nothing may still leave a SET of consistent levels (``when_flat = "consistent_set"``,
:func:`consistent_set`); the predictions then run at one of them and the report says it is a set. Every other
condition then runs at it as a prediction, never adjusted (:mod:`cotcal.vtests.spread_campaign`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cotcal.config import Case
from cotcal.vtests.spread import level_case, make_point, test_config
from cotcal.workspace import PointSpec

RESPONSE = "exposed_fraction_pct"
KIND = "identification"
#: The identified value is rounded to this (m for a length): far below its interval's width.
RESOLUTION = 1e-4


def identification_points(case: Case, *, quick: bool = False) -> list[PointSpec]:
    """Each level × replicate at the identification condition (replicate k = the main
    campaign's seed k); quick mode runs one replicate per level."""
    test = test_config(case)
    ident = test.identification
    condition = next(c for c in test.conditions if c.name == ident.condition)
    specs = []
    for level in ident.levels:
        variant = level_case(case, level)
        for k in range(1 if quick else ident.replicates):
            spec = make_point(variant, condition, k, check=(KIND, f"{ident.parameter}={level:g}"))
            spec.labels["level"] = level
            specs.append(spec)
    return specs


def inverse_line(x, y, target: float, *, confidence: float = 0.95) -> dict[str, Any]:
    """Line y = a + b·x by least squares, its inverse at ``target`` and Fieller's interval of it.

    The interval is the set of x where ``target`` lies inside the line's confidence band for the
    mean; it is bounded only when the slope is resolved (then it is [lo, hi]); otherwise it is
    unbounded and returned as (−inf, inf).
    """
    from scipy import stats

    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    out: dict[str, Any] = {"n": int(n), "levels": sorted({float(v) for v in x})}
    if n < 3 or len(out["levels"]) < 2:
        return {**out, "ok": False, "reason": "fewer than 3 runs or 2 levels"}
    xm = x.mean()
    sxx = float(((x - xm) ** 2).sum())
    b = float(((x - xm) * (y - y.mean())).sum() / sxx)
    a = float(y.mean() - b * xm)
    resid = y - (a + b * x)
    s2 = float((resid**2).sum() / (n - 2))
    t = float(stats.t.ppf(0.5 + confidence / 2, n - 2))
    se_b = math.sqrt(s2 / sxx)
    out.update(intercept=a, slope=b, slope_ci95=[b - t * se_b, b + t * se_b],
               residual_sd=math.sqrt(s2), t=t, target=target,
               level_means={f"{lv:g}": float(y[x == lv].mean()) for lv in out["levels"]})
    out["slope_resolved"] = bool(abs(b) > t * se_b)
    x_hat = (target - a) / b if b != 0 else math.nan
    out["value"] = x_hat
    # (a + b x − T)² = t² s² (1/n + (x − x̄)²/Sxx), a quadratic in u = x − x̄
    d = a + b * xm - target
    qa = b * b - t * t * s2 / sxx
    qb = 2 * b * d
    qc = d * d - t * t * s2 / n
    disc = qb * qb - 4 * qa * qc
    if qa > 0 and disc >= 0:
        r = math.sqrt(disc)
        out["ci95"] = sorted([xm + (-qb - r) / (2 * qa), xm + (-qb + r) / (2 * qa)])
    else:
        out["ci95"] = [-math.inf, math.inf]
    out["ok"] = bool(out["slope_resolved"] and math.isfinite(x_hat))
    if not out["ok"]:
        out["reason"] = ("the slope of η on the level is not resolved (95 % CI "
                         f"{out['slope_ci95'][0]:+.4g} … {out['slope_ci95'][1]:+.4g} includes 0)")
    return out


def identify(case: Case, results: list[dict]) -> dict[str, Any]:
    """The identification from its runs: fit, value, interval, verdict (``identified``)."""
    test = test_config(case)
    ident = test.identification
    condition = next(c for c in test.conditions if c.name == ident.condition)
    runs = [r for r in results if r["labels"].get("check") == KIND]
    ok = [r for r in runs if r.get("status") == "ok"
          and math.isfinite(r["responses"].get(RESPONSE, math.nan))]
    x = [r["labels"]["level"] for r in ok]
    y = [r["responses"][RESPONSE] for r in ok]
    fit = inverse_line(x, y, condition.measured_exposed_pct)
    lo, hi = ident.search_range
    out: dict[str, Any] = {
        "parameter": ident.parameter, "condition": ident.condition,
        "target_pct": condition.measured_exposed_pct, "search_range": [lo, hi],
        "levels": list(ident.levels), "replicates_per_level": ident.replicates,
        "criterion": ident.criterion, "runs": len(runs), "runs_ok": len(ok),
        "runs_failed": len(runs) - len(ok), "fit": fit,
        "per_level": _per_level(ok),
    }
    value = fit.get("value", math.nan)
    if not fit["ok"]:
        out.update(identified=False, reason=fit["reason"])
        out["replicates_needed"] = _replicates_to_resolve(fit, ident.replicates)
        if ident.when_flat == "consistent_set":
            out.update(consistent_set(out["per_level"], condition.measured_exposed_pct,
                                      reason=fit["reason"]))
    elif not lo <= value <= hi:
        out.update(identified=False, reason=(
            f"the line reaches the bench's η {condition.measured_exposed_pct:g} % at "
            f"{ident.parameter} = {value:.4g}, outside the search range [{lo:g}, {hi:g}]"))
    else:
        out.update(identified=True, value=round(value / RESOLUTION) * RESOLUTION,
                   extrapolated=bool(value < ident.levels[0] or value > ident.levels[-1]))
    out["line"] = _line(out)
    return out


def consistent_set(per_level: dict[str, dict[str, Any]], target: float, *,
                   reason: str) -> dict[str, Any]:
    """The identified SET when the line cannot resolve a point (``when_flat = "consistent_set"``).

    A level is consistent when its 95 % interval of η holds the bench's ``target``. The set must
    be adjacent levels (a gap means η is not flat across it, and the set would not be an
    interval); the predictions then run at the consistent level whose mean is nearest
    ``target``, and the set's range stands where a point's confidence interval would.
    """
    levels = sorted(per_level, key=float)
    inside = [lv for lv in levels if per_level[lv]["n"] > 1
              and per_level[lv]["ci95_pct"][0] <= target <= per_level[lv]["ci95_pct"][1]]
    out: dict[str, Any] = {"method": "consistent_set", "consistent_levels": [float(v) for v in inside]}
    if not inside:
        return {**out, "reason": f"{reason}; and no level's 95 % interval of η holds {target:g} %"}
    first, last = levels.index(inside[0]), levels.index(inside[-1])
    if last - first + 1 != len(inside):
        gap = [lv for lv in levels[first:last + 1] if lv not in inside]
        return {**out, "reason": (f"{reason}; and the levels consistent with {target:g} % are not "
                                  f"adjacent (level {', '.join(gap)} between them is not)")}
    nearest = min(inside, key=lambda lv: abs(per_level[lv]["mean_pct"] - target))
    return {**out, "identified": True, "set_valued": True, "value": float(nearest),
            "consistent_range": [float(inside[0]), float(inside[-1])],
            "extrapolated": False, "flat_reason": reason}


def _replicates_to_resolve(fit: dict[str, Any], per_level: int) -> int | None:
    """Runs per level at which the measured slope would be resolved (its 95 % half-width below
    |slope|), at the measured residual sd: se(slope) falls as 1/sqrt(n)."""
    slope = fit.get("slope")
    if not slope or "slope_ci95" not in fit:
        return None
    half = (fit["slope_ci95"][1] - fit["slope_ci95"][0]) / 2
    return math.ceil(per_level * (half / abs(slope)) ** 2)


def _per_level(ok: list[dict]) -> dict[str, dict[str, Any]]:
    from cotcal.stats.effects import t_interval

    out = {}
    for level in sorted({r["labels"]["level"] for r in ok}):
        vals = [r["responses"][RESPONSE] for r in ok if r["labels"]["level"] == level]
        # a run whose box never emptied has no discharge rate (None): left out of the mean
        rates = _finite(r["responses"].get("discharge_rate_kg_s") for r in ok if r["labels"]["level"] == level)
        layers = _finite(r["responses"].get("belt_layers_weighted") for r in ok if r["labels"]["level"] == level)
        lo, hi = t_interval(vals) if len(vals) > 1 else (math.nan, math.nan)
        out[f"{level:g}"] = {
            "n": len(vals), "mean_pct": float(np.mean(vals)),
            # η is a share: its interval is cut to 0–100 (coverage kept), as the conditions' are
            "ci95_pct": [max(lo, 0.0), min(hi, 100.0)] if len(vals) > 1 else [lo, hi],
            "discharge_rate_kg_s_mean": float(np.nanmean(rates)) if rates else math.nan,
            "belt_layers_weighted_mean": float(np.nanmean(layers)) if layers else math.nan}
    return out


def _finite(values) -> list[float]:
    return [float(v) for v in values if isinstance(v, int | float) and math.isfinite(v)]


def _line(out: dict[str, Any]) -> str:
    fit = out["fit"]
    head = (f"{out['parameter']} on {out['condition']} ({out['runs_ok']} runs at "
            f"{len(out['levels'])} levels)")
    if out.get("set_valued"):
        lo, hi = out["consistent_range"]
        return (f"SET-IDENTIFIED {out['parameter']} ∈ [{lo:.4g}, {hi:.4g}] from {head}: η is "
                f"flat there ({out['flat_reason']}), every level in it holds the bench's "
                f"{out['target_pct']:g} % inside its 95 % interval; predicted at "
                f"{out['value']:.4g}, the one whose mean is nearest — a set, not a point: test 1 "
                "cannot tell its values apart")
    if not out["identified"]:
        need = out.get("replicates_needed")
        return (f"NOT IDENTIFIED: {head}: {out['reason']}" + (
            f"; at the measured slope ({fit['slope']:+.4g}) and residual sd "
            f"({fit['residual_sd']:.2f} points) it would be resolved with ~{need} runs per level"
            if need else ""))
    lo, hi = fit["ci95"]
    return (f"identified {out['parameter']} = {out['value']:.4g} (95 % CI {lo:.4g} … {hi:.4g}) "
            f"from {head}: η = {fit['intercept']:.1f} {fit['slope']:+.1f}·x, residual sd "
            f"{fit['residual_sd']:.2f} points" + (" — EXTRAPOLATED beyond the levels"
                                                  if out["extrapolated"] else ""))


def plot(ident: dict[str, Any], runs: list[dict], out_dir) -> str | None:
    """η of every identification run against the level, the line, the bench's η and the
    identified value with its interval → ``spread_identification.png``."""
    fit = ident.get("fit") or {}
    if "slope" not in fit:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in runs if r["labels"].get("check") == KIND and r.get("status") == "ok"]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot([r["labels"]["level"] for r in ok], [r["responses"][RESPONSE] for r in ok], "k.",
            label=f"runs (n = {len(ok)})")
    xs = np.linspace(*ident["search_range"], 50)
    ax.plot(xs, fit["intercept"] + fit["slope"] * xs, "tab:green", lw=1.2, label="line")
    ax.axhline(ident["target_pct"], color="0.5", ls="--", lw=1,
               label=f"bench {ident['condition']}: {ident['target_pct']:g} %")
    if ident.get("set_valued"):
        lo, hi = ident["consistent_range"]
        ax.axvspan(lo, hi, color="tab:orange", alpha=0.15,
                   label="consistent set (levels whose 95 % CI holds the bench)")
        ax.axvline(ident["value"], color="tab:orange", lw=1.5,
                   label=f"predicted at {ident['value']:.4g}")
    elif ident.get("identified"):
        lo, hi = fit["ci95"]
        ax.axvspan(lo, hi, color="tab:green", alpha=0.15, label="95 % interval (Fieller)")
        ax.axvline(ident["value"], color="tab:green", lw=1.5,
                   label=f"identified {ident['value']:.4g}")
    ax.set_xlabel(f"{ident['parameter']} (tests.spread)")
    ax.set_ylabel("residues exposed η [%]")
    ax.set_title(ident["line"][:90], fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "spread_identification.png", dpi=110)
    plt.close(fig)
    return "spread_identification.png"
