"""The sequential strategy's verification: a local regression along the identified direction.

Why not one point. A confirmation at one parameter set x needs the t interval of its mean inside
target ± tol, i.e. ``n ≈ (z·σ / (tol − |bias|))²`` runs, where bias = θ(x) − T is how far the
surrogate's candidate is off. On cotton (σ ≈ 14.5°, tol = 0.95°) that is ~900 runs on target but
~1900 at a bias of 0.3° and ~4000 at 0.5°; the surrogate, fitted to point means of 8 runs, cannot
place its candidate closer than a few tenths of a degree, so single-point verifications were
started and abandoned until the budget ran out.

What is done instead. Runs are placed at three levels s = c − 1, c, c + 1 on a line
x(s) = x₀ + s·h·g through the candidate x₀, along the surrogate's gradient g (the direction the
angle identifies; for cotton, mostly the cohesion), with the step h sized so that the surrogate
predicts a change of :data:`STEP_TOLERANCES` tolerances per step (small enough for the response
to be straight, large enough that a bias of a few tenths moves the answer by a fraction of a
step). A straight line θ(s) = a + b·s is fitted by least squares to every run of the
verification, and the reported solution is x(s*), where s* is the line's crossing of the target,
clipped to the sampled range. Its mean is estimated by the line at s*, with the regression's
standard error ``σ̂·sqrt(1/N + (s* − s̄)²/S_ss)`` and Student's t with the residual dof N − 2. With
s* within a few tenths of the design centre this is within ~10 % of σ²/N, so the confirmation
costs about (z·σ/tol)² runs (N*) whatever the candidate's bias. When the design's centre is off
target with confidence (the line's interval there excludes the target), the crossing lies more
than half a span away and the slope has the surrogate's sign (the line runs up its gradient), the
levels move along the line towards it, one span at a time, at most :data:`MAX_MOVES` times. The
slope need not be significant to move one span: the sign of the centre's offset and the
surrogate's already say which way (cotton seed 2, slope 1.6°/step at sd 16.7°: a 2-standard-error
slope took 627 runs at the first levels); only a "rejected" (the crossing outside the box) needs a
slope :data:`MOVE_SLOPE_SE` standard errors from zero. Every run already made is kept (they stay
on the line); after a move each chunk's runs go where they bring s̄ closest to the crossing
(:func:`_allocate`), so the lever term shrinks back towards σ²/N instead of the runs before the
move holding s̄ back (seed 2 before: 1658 runs, s̄ ≈ 1.0 against s* = 2.53, an interval 1.6×
wider than σ/√N, `budget_exhausted`). Choosing levels from earlier runs keeps least squares valid: the design is
predictable from the past (Lai & Wei 1982). (Cotton, seed 0, with the levels fixed: a candidate
2.6° off, its crossing a step away, the lever 2.5×, 1488 runs without a decision; seed 1, with
moves of two steps on a 2-σ slope: a jump onto a cliff, 34° against 48° a quarter step away.)

A bend the pure error shows strongly before any decision (lack of fit p < :data:`BEND_P`, strict
because it is tested at every look) halves the span around the crossing, at most
:data:`MAX_SHRINKS` times, and from then on the line is fitted to the runs within :data:`WINDOW`
spans of the centre only (a local line with a fixed window; the runs outside stay data for the
surrogate). The surrogate's own bend sizes the first step: the fit at the centre of three equal
levels is off by 2/3 of the curvature per step, kept below :data:`CURVATURE_SHARE` of the tolerance.

What "confirmed" means is unchanged: the ``confidence`` interval of the mean at the reported
parameter set lies inside target ± tol. Three guards keep that honest:

- **Lack of fit.** Every level is replicated, so the residual splits into pure error (within
  levels, N − L dof) and lack of fit (L − 2 dof); the F test of lack of fit against pure error runs
  whenever the interval would confirm, and a significant lack of fit (p < :data:`LACK_OF_FIT_P`)
  rejects the verification (outcome ``lack_of_fit``): its runs become data for the surrogate.
- **Small samples.** While the residual dof are below :data:`GUARD_DOF`, the sd used is the larger
  of the residual sd and the scatter pooled over the campaign's replicated points (with that
  estimate's dof), so a lucky quiet start cannot confirm.
- **Sequential looks.** The interval is re-computed after every chunk and the loop stops at the
  first look whose interval fits. When the crossing lies inside the sampled range the estimate at
  s* *is* the target, so the stopping rule depends on the data almost only through σ̂ and s*, not
  through the error of the mean: it is a fixed-width sequential interval (Chow & Robbins 1965),
  whose coverage tends to the nominal level. tests/unit/calibrate/test_line_verification.py
  measures the coverage of the interval at the reported point by simulation.

The runs needed are predicted after the first chunk (at most :data:`FIRST_LOOK` runs) from σ̂,
printed, and recorded (``predicted_runs``: N* at the design's centre; ``predicted_runs_at_crossing``
with the lever of the present crossing); a verification whose N* exceeds its cap or what the
budget leaves (judged after two looks) stops as ``futile``.

Measured by simulation (this module on a straight response with scatter, candidates up to ±tol/2
off, 1000 / 300 verifications): coverage of the interval at the reported point 0.96–0.98 at
σ = 4° and 14.5°; confirmed 94–95 % (the rest: lack-of-fit false alarms at its 5 % level); runs
1.1 N* on average (970 at σ = 14.5°, N* = 895). Near a cliff the straight line is the weak point:
a response flat at 48° above a drop to 34° just past the target's crossing gave 4 false
confirmations in 100 verifications (4 %, the stated 5 % error rate held, but only just).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: The surrogate's predicted change of the angle over one step of the line, in tolerances.
STEP_TOLERANCES = 4.0
#: The step's length in the unit cube stays within these bounds (a flat or noisy surrogate
#: gradient must not throw the levels across the box).
STEP_BOUNDS = (0.01, 0.12)
#: The surrogate's predicted bias of the line at its centre (from its bend) stays below this share
#: of the tolerance.
CURVATURE_SHARE = 0.1
#: The design may move to the line's crossing this many times before the verification gives up.
MAX_MOVES = 4
#: Lack of fit against pure error rejects a confirmation below this p value.
LACK_OF_FIT_P = 0.05
#: Below this many residual dof, the pooled scatter guards the sd.
GUARD_DOF = 60
#: A move needs a slope this many standard errors from zero, and goes at most this many spans.
MOVE_SLOPE_SE = 2.0
MOVE_SPANS = 1.0
#: After a bend, the line is fitted to the runs within this many spans of the design's centre.
WINDOW = 1.5
#: A lack of fit this strong before any decision halves the span (at most MAX_SHRINKS times);
#: strict, as it is tested at every look.
BEND_P = 0.001
MAX_SHRINKS = 2
#: Runs of the first look, after which the runs needed are predicted.
FIRST_LOOK = 30


@dataclass(frozen=True)
class Line:
    """x(s) = centre + s·step in the unit cube, for s in [s_min, s_max] (inside the box)."""

    centre: np.ndarray
    step: np.ndarray
    s_min: float
    s_max: float
    slope_deg: float  # the surrogate's predicted change per step

    def at(self, s: float) -> np.ndarray:
        return self.centre + s * self.step


def line_through(model, x0: np.ndarray, active: np.ndarray, tol: float, k_index: int,
                 k_ceiling: float) -> Line:
    """The line through ``x0`` along the surrogate's gradient (central differences over the
    searched factors), its step sized for :data:`STEP_TOLERANCES` tolerances, clipped to the box
    and below the cohesion ceiling."""
    eps = 0.02
    grad = np.zeros(x0.size)
    for i in np.flatnonzero(active):
        lo, hi = x0.copy(), x0.copy()
        lo[i], hi[i] = max(0.0, x0[i] - eps), min(1.0, x0[i] + eps)
        mean, _ = model.predict(np.vstack([lo, hi]))
        grad[i] = (mean[1] - mean[0]) / (hi[i] - lo[i])
    norm = float(np.linalg.norm(grad))
    if norm == 0.0:  # a flat surrogate: fall back to the cohesion axis (or the first searched one)
        grad[k_index if active[k_index] else int(np.flatnonzero(active)[0])] = 1.0
        norm = 1.0
    length = float(np.clip(STEP_TOLERANCES * tol / norm, *STEP_BOUNDS))
    # a line through a bend: with equal runs at c − 1, c, c + 1 the fit at the centre is off by
    # 2/3 of the curvature per step (c₂ in θ = a + b·s + c₂·s²); shrink the step (c₂ ∝ h²) until the
    # surrogate's own bend costs at most CURVATURE_SHARE of the tolerance
    for _ in range(4):
        ahead, back = np.clip(x0 + grad / norm * length, 0, 1), np.clip(x0 - grad / norm * length, 0, 1)
        mean, _ = model.predict(np.vstack([back, x0, ahead]))
        bend = abs(mean[0] + mean[2] - 2 * mean[1]) / 2
        if 2 / 3 * bend <= CURVATURE_SHARE * tol or length <= STEP_BOUNDS[0]:
            break
        length = max(STEP_BOUNDS[0], length * math.sqrt(CURVATURE_SHARE * tol / (2 / 3 * bend)))
    step = grad / norm * length
    upper = np.where(np.arange(x0.size) == k_index, k_ceiling, 1.0)
    s_min, s_max = -math.inf, math.inf
    for i in np.flatnonzero(step):
        a, b = (0.0 - x0[i]) / step[i], (upper[i] - x0[i]) / step[i]
        s_min, s_max = max(s_min, min(a, b)), min(s_max, max(a, b))
    return Line(x0.copy(), step, min(s_min, 0.0), max(s_max, 0.0), norm * length)


@dataclass(frozen=True)
class LineFit:
    """The straight line over a verification's runs and the interval at its reported point."""

    n: int
    levels: int
    intercept: float
    slope: float
    slope_se: float
    s_star: float
    mean: float
    ci: tuple[float, float]
    sd: float
    dof: int
    lack_of_fit_f: float
    lack_of_fit_p: float
    crossing: float
    predicted_runs: float  # at the present crossing (noisy while the line is)
    floor_runs: float  # at the design's centre: no design of this kind needs fewer
    s_bar: float
    sss: float
    tq: float

    def at(self, s: float) -> tuple[float, float]:
        """The line's mean at ``s`` and the half-width of its interval there."""
        lever = 1 / self.n + ((s - self.s_bar) ** 2 / self.sss if self.sss > 0 else 0.0)
        return self.intercept + self.slope * s, self.tq * self.sd * math.sqrt(lever)


def fit_line(s: np.ndarray, y: np.ndarray, target: float, tol: float, confidence: float,
             guard_sd: float = math.nan, guard_dof: int = 0) -> LineFit:
    """Least-squares line y = a + b·s, its crossing of ``target`` (s* clipped to the sampled
    range), the t interval of the mean at s*, the lack-of-fit F test and the total runs the same
    design would need for the interval to be ±tol wide."""
    from scipy.stats import f as fisher
    from scipy.stats import t as student

    s, y = np.asarray(s, float), np.asarray(y, float)
    n = s.size
    s_bar = float(s.mean())
    sss = float(np.sum((s - s_bar) ** 2))
    y_bar = float(y.mean())
    slope = float(np.sum((s - s_bar) * (y - y_bar)) / sss) if sss > 0 else 0.0
    resid = y - (y_bar + slope * (s - s_bar))
    dof = n - 2 if sss > 0 else n - 1
    sd = math.sqrt(float(np.sum(resid**2)) / dof) if dof > 0 else math.nan
    if dof < GUARD_DOF and math.isfinite(guard_sd) and guard_sd > sd and guard_dof > dof:
        sd, dof = guard_sd, guard_dof
    crossing = s_bar + (target - y_bar) / slope if slope else (math.inf if target > y_bar else -math.inf)
    s_star = float(np.clip(crossing, s.min(), s.max()))
    lever = 1 / n + ((s_star - s_bar) ** 2 / sss if sss > 0 else 0.0)
    tq = float(student.ppf(0.5 + confidence / 2, dof)) if dof > 0 else math.nan
    mean = y_bar + slope * (s_star - s_bar)
    half = tq * sd * math.sqrt(lever)
    # lack of fit: level means against the line, over pure error within the levels
    values, index = np.unique(s, return_inverse=True)
    level_mean = np.bincount(index, y) / np.bincount(index)
    pure = float(np.sum((y - level_mean[index]) ** 2))
    lof_dof, pure_dof = values.size - 2, n - values.size
    lof_f, lof_p = math.nan, math.nan
    if lof_dof > 0 and pure_dof > 0 and pure > 0:
        lof_f = (float(np.sum(resid**2)) - pure) / lof_dof / (pure / pure_dof)
        lof_p = float(fisher.sf(lof_f, lof_dof, pure_dof))
    # the same design shape at N runs: lever·n is fixed, so the half-width shrinks as 1/sqrt(N)
    floor = (tq * sd / tol) ** 2 if math.isfinite(half) else math.inf
    predicted = floor * lever * n
    slope_se = sd / math.sqrt(sss) if sss > 0 else math.inf
    return LineFit(n, int(values.size), y_bar - slope * s_bar, slope, slope_se, s_star, float(mean),
                   (float(mean - half), float(mean + half)), sd, dof, lof_f, lof_p, float(crossing),
                   float(predicted), float(floor), s_bar, sss, tq)


@dataclass(frozen=True)
class LineVerificationSettings:
    target: float
    tol: float
    confidence: float
    chunk: int  # runs per look after the first (spread over the three levels)
    min_per_level: int = 2
    max_runs: int = 2000  # this verification's cap
    expected_runs: int | None = None  # what one on-target point needs at the pooled scatter


def verify_along_line(run_levels: Callable[[list[tuple[float, int]]], list[tuple[float, np.ndarray]]],
                      line: Line, settings: LineVerificationSettings, budget: int, *,
                      guard_sd: float = math.nan, guard_dof: int = 0,
                      note: Callable[[str], None] = lambda text: None) -> dict:
    """Chunks of runs at the levels c − 1, c, c + 1 of ``line`` until the interval at the line's
    crossing is inside target ± tol (``confirmed``, or ``lack_of_fit``), the crossing stays
    outside the reach of :data:`MAX_MOVES` moves (``rejected``), the predicted runs exceed the
    cap or ``budget`` (``futile``), or ``budget`` is spent (``inconclusive``/``no_budget``).

    ``run_levels([(s, n), …])`` runs n fresh seeds at x(s) for each level and returns the
    successful angles per level. Returns the verification record (``s_star``, fit, levels …)."""
    target, tol = settings.target, settings.tol
    # centred on the candidate unless the box cuts the line shorter than a step on one side
    centre = float(np.clip(0.0, line.s_min + 1, line.s_max - 1)) if line.s_max - line.s_min >= 2 \
        else (line.s_min + line.s_max) / 2
    span, moves, shrinks = 1.0, 0, 0
    s_all, y_all = np.empty(0), np.empty(0)
    spent, outcome, fit, predicted_first, predicted_crossing = 0, "no_budget", None, None, None
    # the first look: half what one point would need at the pooled scatter, at most FIRST_LOOK
    first = FIRST_LOOK if settings.expected_runs is None else min(FIRST_LOOK, settings.expected_runs / 2)
    per_level = max(settings.min_per_level, math.ceil(first / 3))
    inside = np.empty(0, bool)
    while True:
        levels = _levels(centre, span, line)
        room = (min(budget, settings.max_runs) - spent) // len(levels)  # the cap is never passed
        if room < settings.min_per_level:
            break
        ask = _allocate(levels, min(per_level, room) * len(levels), s_all[inside],
                        fit.crossing if fit is not None and moves else None, settings.min_per_level)
        outcome = "inconclusive"
        for s, angles in run_levels(ask):
            angles = angles[np.isfinite(angles)]
            s_all, y_all = np.append(s_all, np.full(angles.size, s)), np.append(y_all, angles)
        spent += sum(k for _, k in ask)
        # after a bend was seen the line is local: only the runs within WINDOW spans of the
        # present centre make it (before, every run does: a move must not throw runs away)
        inside = np.abs(s_all - centre) <= WINDOW * span + 1e-9 if shrinks else np.ones(s_all.size, bool)
        s_fit, y_fit = s_all[inside], y_all[inside]
        if np.unique(s_fit).size < 2 or s_fit.size < 4:
            continue
        fit = fit_line(s_fit, y_fit, target, tol, settings.confidence, guard_sd, guard_dof)
        if predicted_first is None:
            predicted_first, predicted_crossing = fit.floor_runs, fit.predicted_runs
            note(f"verification along the line: {fit.n} runs, sd {fit.sd:.2f}°, slope "
                 f"{fit.slope:.2f}°/step, crossing at s = {fit.crossing:+.2f}: the interval needs "
                 f"≈ {_runs(fit.floor_runs)} runs in all (N*; {_runs(fit.predicted_runs)} if the "
                 f"crossing stays there), {budget} left"
                 + (f"; at the campaign's pooled sd {guard_sd:.2f}° ({guard_dof} dof): "
                    f"≈ {_runs(fit.floor_runs * (guard_sd / fit.sd) ** 2)}"
                    if math.isfinite(guard_sd) and guard_sd != fit.sd else ""))
        lo, hi = fit.ci
        if target - tol <= lo and hi <= target + tol:
            outcome = "lack_of_fit" if fit.lack_of_fit_p < LACK_OF_FIT_P else "confirmed"
            break
        # a bend the pure error shows strongly before any decision (a cliff, a change of
        # regime): halve the span around the crossing, so the line is fitted where it is straight
        if fit.lack_of_fit_p < BEND_P and shrinks < MAX_SHRINKS:
            shrinks += 1
            span /= 2
            centre = float(np.clip(np.clip(fit.crossing, centre - span, centre + span),
                                   line.s_min + span, line.s_max - span))
            note(f"verification: lack of fit p = {fit.lack_of_fit_p:.2g} on the line, its span "
                 f"halved to {span:g} step around s = {centre:+.2f}")
            continue
        # the design's centre is off target with confidence and the crossing more than half a
        # span away: move the levels towards it (one span at a time), keeping the runs made
        # (they are on the same line); the lever (s* − s̄)² then shrinks as runs accrue. One span
        # needs only the slope's sign to agree with the surrogate's; leaving the line needs a sure slope
        centre_mean, centre_half = fit.at(centre)
        sure = abs(fit.slope) > MOVE_SLOPE_SE * fit.slope_se
        off = abs(fit.crossing - centre) > 0.5 * span and abs(centre_mean - target) > centre_half \
            and (sure or fit.slope * line.slope_deg > 0)
        beyond = not s_fit.min() - 0.5 * span <= fit.crossing <= s_fit.max() + 0.5 * span
        if off and sure and (not line.s_min <= fit.crossing <= line.s_max or (moves >= MAX_MOVES and beyond)):
            outcome = "rejected"  # the target is not on this line inside the box, or not near
            break
        if off and moves < MAX_MOVES:
            moves += 1
            centre = float(np.clip(np.clip(fit.crossing, centre - MOVE_SPANS * span,
                                           centre + MOVE_SPANS * span),
                                   line.s_min + span, line.s_max - span))
            note(f"verification moves along the line to s = {centre:+.2f} (crossing "
                 f"{fit.crossing:+.2f}, slope {fit.slope:.2f} ± {fit.slope_se:.2f}°/step)")
            continue
        # futile only on the floor: the crossing of an early line is too noisy to price
        if spent >= 2 * FIRST_LOOK and fit.floor_runs > min(settings.max_runs, budget):
            outcome = "futile"
            break
        per_level = max(settings.min_per_level,
                        math.ceil(min(settings.chunk, (fit.predicted_runs - fit.n) / 2) / 3))
    record = {"method": "local line", "outcome": outcome, "n": int(inside.sum()), "runs": spent,
              "moves": moves, "span_steps": span, "shrinks": shrinks, "predicted_runs": predicted_first,
              "predicted_runs_at_crossing": predicted_crossing,
              "line": {"centre": line.centre.tolist(), "step": line.step.tolist(),
                       "predicted_slope_deg": line.slope_deg}}
    if fit is None:
        return {**record, "s_star": 0.0, "mean": math.nan, "ci_deg": [math.nan, math.nan],
                "sd": math.nan, "levels": []}
    values = np.unique(s_all)
    return {**record, "bend_deg": _bend(s_all[inside], y_all[inside]), "s_star": fit.s_star,
            "mean": fit.mean, "ci_deg": list(fit.ci), "sd": fit.sd,
            "dof": fit.dof, "slope_deg_per_step": fit.slope, "slope_se": fit.slope_se,
            "crossing": fit.crossing, "floor_runs_final": fit.floor_runs,
            "predicted_runs_final": fit.predicted_runs,
            "lack_of_fit": {"F": fit.lack_of_fit_f, "p": fit.lack_of_fit_p,
                            "dof": [int(fit.levels - 2), int(fit.n - fit.levels)]},
            "levels": [{"s": float(v), "n": int(np.sum(s_all == v)),
                        "mean": float(np.mean(y_all[s_all == v])),
                        "in_line": bool(inside[s_all == v].all())} for v in values]}


def _levels(centre: float, span: float, line: Line) -> list[float]:
    """c − span, c, c + span, squeezed into the box if the line is shorter there."""
    lo, hi = max(line.s_min, centre - span), min(line.s_max, centre + span)
    return sorted({round(lo, 6), round((lo + hi) / 2, 6), round(hi, 6)})


def _allocate(levels: list[float], total: int, s_old: np.ndarray, crossing: float | None,
              min_per_level: int) -> list[tuple[float, int]]:
    """Split a chunk of ``total`` runs over ``levels`` so that the line's interval at its present
    crossing (clipped to the levels) is as narrow as these runs can make it.

    The variance there is σ²·(1/N + (s* − s̄)²/S_ss): 1/N is the same wherever a run goes, the lever
    term is not. After a move, the runs made before it sit on one side of the crossing and pull s̄
    away from s*, so equal shares on the new levels leave the interval up to ~2.6× wider than σ²/N
    (cotton seed 2: 1658 runs, s̄ 1.0 against s* 2.53). Each run goes to the level that lowers the
    lever most, after ``min_per_level`` on every level (pure error for the lack-of-fit test). The
    split depends on past runs only, so least squares stays valid (a predictable design)."""
    if crossing is None or not math.isfinite(crossing) or total < len(levels) * min_per_level:
        return [(s, total // len(levels)) for s in levels]
    aim = float(np.clip(crossing, min(levels), max(levels)))
    counts = dict.fromkeys(levels, min_per_level)
    n = s_old.size + min_per_level * len(levels)
    s1 = float(s_old.sum()) + min_per_level * sum(levels)
    s2 = float(np.sum(s_old**2)) + min_per_level * sum(v * v for v in levels)

    def lever(n: int, s1: float, s2: float) -> float:
        sss = s2 - s1 * s1 / n
        return (aim - s1 / n) ** 2 / sss if sss > 1e-12 else math.inf

    for _ in range(total - min_per_level * len(levels)):
        best = min(levels, key=lambda v: lever(n + 1, s1 + v, s2 + v * v))
        counts[best] += 1
        n, s1, s2 = n + 1, s1 + best, s2 + best * best
    return list(counts.items())


def _runs(value: float) -> str:
    return f"{value:.0f}" if math.isfinite(value) else "∞"


def _bend(s: np.ndarray, y: np.ndarray) -> list[float] | None:
    """The data's own curvature per step, c₂ of a quadratic least-squares fit, with its standard
    error (None below three levels): how far the straight line could be bent, for the record."""
    if np.unique(s).size < 3 or s.size < 4:
        return None
    design = np.column_stack([np.ones_like(s), s - s.mean(), (s - s.mean()) ** 2])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    resid = y - design @ coef
    var = float(resid @ resid) / (s.size - 3)
    cov = var * np.linalg.inv(design.T @ design)
    return [float(coef[2]), float(math.sqrt(cov[2, 2]))]
