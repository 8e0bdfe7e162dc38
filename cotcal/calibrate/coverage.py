"""Coverage of the sequential strategy's credible ranges, measured on twin experiments (issue #23).

A reported 90 % range means something only if, over many calibrations whose truth is known, it
contains the truth about 90 % of the time. This module measures that on the **fast tier**:
synthetic response surfaces that carry the pathologies measured on the real heaps, so that
hundreds of twins run in minutes. They stand in for LIGGGHTS *only here*, in the statistics of the
strategy; no result of a virtual test is ever taken from them.

Each twin: a truth drawn uniformly from the factor box (seeded), a target that is the mean of runs
at the truth sized like ``cotcal twin``'s (95 % half-width at most the tolerance), the real
:func:`~cotcal.calibrate.sequential.run_sequential` loop against it, then per factor: is the truth
inside the reported 5–95 % range (the **90 %** range), and its rank among the family (simulation-
based calibration: under a calibrated posterior the ranks are uniform).

Surfaces (unit cube u = restitution, rolling friction, static friction, cohesion; angle in °):

- ``ridge``: one angle, four factors (a 3-D manifold of solutions), Gaussian scatter;
- ``flat``: restitution and static friction have no effect (flat directions: never identified);
- ``cliff``: the angle rises steeply towards the top of the cohesion range, where a growing share
  of runs fails because the spheres sink into each other (the real failure reason, "sank");
- ``bimodal``: below a cohesion threshold a share of the runs forms no pile (0°, as the repose
  test records it): a mixture of 0° and a heap, scatter up to ~25° near the threshold.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cotcal.calibrate.evaluator import FACTORS, RESPONSE

#: The cotton case's repose factor box (cases/cotton.toml [tests.repose.factors]).
BOX = {"restitution": (0.15, 0.75), "rolling_friction": (0.10, 0.20),
       "static_friction": (0.44, 1.16), "cohesion_energy_density": (0.0, 1400.0)}
LEVEL = 0.90  # the 5–95 % range
SANK_REASON = "MeasurementError: spheres sank into each other (synthetic surface)"


def _heap(u: np.ndarray) -> np.ndarray:
    """The common heap: every factor moves the angle (a ridge), cohesion most and convexly, and
    the frictions' and restitution's effects fade as cohesion takes over (an interaction a
    stationary GP extrapolates badly)."""
    k = u[..., 3]
    return 20 + 30 * k**2 + (1 - 0.7 * k) * (12 * u[..., 1] + 8 * u[..., 2] - 6 * u[..., 0])


def _sigmoid(x):
    return 1 / (1 + np.exp(-x))


@dataclass(frozen=True)
class Surface:
    """A synthetic repose response: mean heap angle, scatter, failure and no-pile probabilities."""

    name: str
    sd: float = 3.0  # run-to-run scatter of a heap, degrees

    def heap(self, u):
        u = np.asarray(u, float)
        if self.name == "flat":
            return 22 + 32 * u[..., 3] ** 2 + (1 - 0.7 * u[..., 3]) * 12 * u[..., 1]
        if self.name == "cliff":  # steep towards the sinking ceiling
            return _heap(u) + 160 * np.maximum(u[..., 3] - 0.6, 0) ** 2
        return _heap(u)

    def p_sank(self, u):
        u = np.asarray(u, float)
        return _sigmoid((u[..., 3] - 0.84) / 0.015) if self.name == "cliff" else 0 * u[..., 3]

    def p_no_pile(self, u):
        u = np.asarray(u, float)
        return _sigmoid((0.42 - u[..., 3]) / 0.05) if self.name == "bimodal" else 0 * u[..., 3]

    def mean(self, u):
        """Expected angle of a successful run (no-pile runs count as 0°, as the test records)."""
        return (1 - self.p_no_pile(u)) * self.heap(u)

    def truth_ok(self, u) -> bool:
        """A truth the twin command accepts: below the sinking ceiling, and a heap on average."""
        return bool(self.p_sank(u) < 0.05 and self.mean(u) > 15)

    def runs(self, u_rows: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
        """(angle, sank) per row of unit-cube points."""
        u = np.atleast_2d(u_rows)
        angle = self.heap(u) + rng.normal(0, self.sd, len(u))
        angle = np.where(rng.random(len(u)) < self.p_no_pile(u), 0.0, angle)
        return angle, rng.random(len(u)) < self.p_sank(u)


SURFACES = ("ridge", "flat", "cliff", "bimodal")


class SyntheticEvaluator:
    """``evaluate(stage, rows)`` (the strategies' interface) on a :class:`Surface`."""

    def __init__(self, surface: Surface, seed: int, bounds=BOX):
        self.surface, self.rng, self.bounds = surface, np.random.default_rng(seed), bounds

    def unit(self, rows: list[dict]) -> np.ndarray:
        return np.array([[(r[f] - self.bounds[f][0]) / (self.bounds[f][1] - self.bounds[f][0])
                          for f in FACTORS] for r in rows], float)

    def __call__(self, stage: str, rows: list[dict]) -> list[dict]:
        if not rows:
            return []
        angle, sank = self.surface.runs(self.unit(rows), self.rng)
        return [{**r, RESPONSE: math.nan, "status": "failed", "reason": SANK_REASON} if s
                else {**r, RESPONSE: float(a), "status": "ok", "reason": ""}
                for r, a, s in zip(rows, angle, sank, strict=True)]


@dataclass(frozen=True)
class TierSettings:
    """One tier: how many twins, and each calibration's budget."""

    n_twins: int = 200
    max_runs: int = 500
    replicates: int = 4
    n_initial: int = 8
    n_candidates: int = 2048
    tolerance_pct: float = 2.0
    seed: int = 0


FAST = TierSettings()
SMOKE = TierSettings(n_twins=8, max_runs=160, replicates=3, n_initial=6, n_candidates=1024)


def draw_truth(surface: Surface, rng) -> np.ndarray:
    while True:
        u = rng.random(len(FACTORS))
        if surface.truth_ok(u):
            return u


def twin_target(surface: Surface, u_truth: np.ndarray, tolerance_pct: float, rng) -> dict:
    """Mean of truth runs sized as ``cotcal twin`` sizes them (pilot of 12, then enough for a
    95 % half-width at most the tolerance, ≤ 1000 runs)."""
    from cotcal.calibrate.twin import AUTO_TARGET_MAX, CONFIDENCE, PILOT_RUNS
    from cotcal.calibrate.verification import replicates_needed

    angles = np.empty(0)
    n = PILOT_RUNS
    while True:
        new, sank = surface.runs(np.repeat(u_truth[None], n - angles.size, axis=0), rng)
        angles = np.append(angles, new[~sank])
        sd = float(np.std(angles, ddof=1))
        tol = tolerance_pct / 100 * float(np.mean(angles))
        need = min(AUTO_TARGET_MAX, replicates_needed(sd, tol, CONFIDENCE) or AUTO_TARGET_MAX)
        if angles.size >= need or n >= AUTO_TARGET_MAX:
            break
        n = max(n + 1, need)
    return {"mean": float(np.mean(angles)), "n": int(angles.size),
            "se": sd / math.sqrt(angles.size)}


def rank_in_family(quantiles: list[float] | None, truth: float) -> float | None:
    """Fraction of the family below the truth, from the family's percentile grid (0 … 100 %)."""
    if not quantiles:
        return None
    q = np.asarray(quantiles, float)
    left, right = np.searchsorted(q, truth, "left"), np.searchsorted(q, truth, "right")
    if right - left > 1:  # ties (a fixed or collapsed factor): the middle of the tied levels
        return float((left + right - 1) / 2 / (q.size - 1))
    if truth <= q[0] or truth >= q[-1]:
        return 0.0 if truth <= q[0] else 1.0
    return float(np.interp(truth, q, np.linspace(0, 1, q.size)))


def run_twin(surface: Surface, index: int, tier: TierSettings, work: Path) -> dict:
    """One synthetic twin: truth, target, the real sequential loop, the verdict inputs."""
    from cotcal.calibrate.sequential import run_sequential
    from cotcal.calibrate.surrogate import SequentialSettings

    rng = np.random.default_rng([tier.seed, SURFACES.index(surface.name), index])
    u = draw_truth(surface, rng)
    truth = {f: BOX[f][0] + u[i] * (BOX[f][1] - BOX[f][0]) for i, f in enumerate(FACTORS)}
    target = twin_target(surface, u, tier.tolerance_pct, rng)
    settings = SequentialSettings(
        target=target["mean"], bounds=BOX, tolerance_pct=tier.tolerance_pct,
        n_initial=tier.n_initial, replicates=tier.replicates, batch_size=2, verify_chunk=20,
        min_verify_chunk=4, max_runs=tier.max_runs, seed=index % 10,
        n_candidates=tier.n_candidates, **_target_sd(target["se"]))
    start = time.process_time()
    summary = run_sequential(work, SyntheticEvaluator(surface, seed=int(rng.integers(2**31))), settings)
    family = summary["family"]
    ranges = family.get("credible_range_5_95") or {}
    quantiles = family.get("quantiles") or {}
    rows = {}
    for f in FACTORS:
        lo, hi = ranges.get(f, (None, None))
        rows[f] = {"truth": truth[f], "range": [lo, hi] if lo is not None else None,
                   "inside": bool(lo <= truth[f] <= hi) if lo is not None else False,
                   "fraction_of_box": (hi - lo) / (BOX[f][1] - BOX[f][0]) if lo is not None else None,
                   "identified": (family.get("identified") or {}).get(f),
                   "rank": rank_in_family(quantiles.get(f), truth[f])}
    return {"surface": surface.name, "index": index, "status": summary["status"],
            "runs": summary["runs"]["total"], "target": target, "n_consistent": family["n_consistent"],
            "emulator_check": family.get("emulator_check"), "factors": rows,
            "cpu_s": round(time.process_time() - start, 2)}


def _target_sd(se: float) -> dict:
    """The target's standard error, if this version of the settings takes one."""
    from cotcal.calibrate.surrogate import SequentialSettings

    return {"target_sd": se} if "target_sd" in SequentialSettings.__dataclass_fields__ else {}


def binomial_interval(k: int, n: int, confidence: float = 0.95) -> list[float]:
    """Clopper–Pearson (exact) interval of a proportion k/n."""
    from scipy.stats import binomtest

    if n == 0:
        return [math.nan, math.nan]
    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="exact")
    return [float(ci.low), float(ci.high)]


def coverage_table(twins: list[dict]) -> dict:
    """Per factor (and per surface × factor): share of truths inside the 90 % range with its
    95 % Clopper–Pearson interval; a twin without a range counts as a miss."""

    def row(sel):
        k = sum(t["factors"][f]["inside"] for t in sel)
        ident = [t for t in sel if t["factors"][f].get("identified")]
        return {"inside": k, "n": len(sel), "coverage": k / len(sel) if sel else math.nan,
                "ci95": binomial_interval(k, len(sel)),
                "identified": len(ident),
                "coverage_identified": (sum(t["factors"][f]["inside"] for t in ident) / len(ident)
                                        if ident else None),
                "median_fraction_of_box": float(np.median(
                    [t["factors"][f]["fraction_of_box"] for t in sel
                     if t["factors"][f]["fraction_of_box"] is not None] or [math.nan]))}

    table = {}
    for f in FACTORS:
        table[f] = row(twins)
        table[f]["by_surface"] = {s: row([t for t in twins if t["surface"] == s])
                                  for s in dict.fromkeys(t["surface"] for t in twins)}
    return table


GOAL = (0.84, 0.96, 0.80)  # the goal: coverage in 84–96 %, none below 80 %


def goal_met(table: dict) -> bool:
    return all(GOAL[0] <= r["coverage"] <= GOAL[1] for r in table.values())


def rank_histogram(twins: list[dict], path: Path, bins: int = 10) -> dict:
    """Per factor, the histogram of the truths' ranks in their families (PNG at ``path``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    counts = {}
    fig = Figure(figsize=(12, 3.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(FACTORS))
    for ax, f in zip(axes, FACTORS, strict=True):
        ranks = [t["factors"][f]["rank"] for t in twins if t["factors"][f]["rank"] is not None]
        hist, edges = np.histogram(ranks, bins=bins, range=(0, 1))
        counts[f] = hist.tolist()
        ax.bar(edges[:-1], hist, width=1 / bins, align="edge", color="tab:blue", edgecolor="white")
        if ranks:
            ax.axhline(len(ranks) / bins, color="k", lw=1, ls="--")
        ax.set_title(f"{f}\n({len(ranks)} twins)", fontsize=9)
        ax.set_xlabel("rank of the truth in its family")
    axes[0].set_ylabel("twins")
    fig.suptitle("Simulation-based calibration: uniform ranks (dashed) = calibrated; a U = too "
                 "narrow, a hump = too wide", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return counts


def rank_uniformity(histogram: dict[str, list[int]]) -> dict[str, float | None]:
    """Chi-square p-value of each factor's rank histogram against uniform ranks."""
    from scipy.stats import chisquare

    return {f: float(chisquare(h).pvalue) if sum(h) >= 5 * len(h) else None
            for f, h in histogram.items()}


def run_coverage(tier: TierSettings = FAST, surfaces=SURFACES, out: Path | None = None,
                 progress=None) -> dict:
    """Every twin of the tier (``n_twins`` split evenly over ``surfaces``), the coverage table
    and, with ``out``, OUT/coverage.json and OUT/rank_histogram.png."""
    import json

    from cotcal.workspace import write_json_atomic

    start, cpu = time.monotonic(), time.process_time()
    twins = []
    per = math.ceil(tier.n_twins / len(surfaces))
    for name in surfaces:
        for i in range(per):
            with tempfile.TemporaryDirectory() as tmp:
                twins.append(run_twin(Surface(name), i, tier, Path(tmp)))
            if progress:
                progress(twins[-1])
    table = coverage_table(twins)
    result = {"tier": tier.__dict__, "level": LEVEL, "range": "5–95 % of the consistent family",
              "goal": {"low": GOAL[0], "high": GOAL[1], "floor": GOAL[2]},
              "surfaces": list(surfaces), "n_twins": len(twins), "coverage": table,
              "goal_met": goal_met(table),
              "statuses": {s: sum(t["status"] == s for t in twins)
                           for s in dict.fromkeys(t["status"] for t in twins)},
              "wall_s": round(time.monotonic() - start, 1),
              "cpu_s": round(time.process_time() - cpu, 1), "twins": twins}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        result["rank_histogram"] = rank_histogram(twins, out / "rank_histogram.png")
        result["rank_uniformity_p"] = rank_uniformity(result["rank_histogram"])
        result["plots"] = {"rank_histogram": "rank_histogram.png"}
        write_json_atomic(out / "coverage.json", json.loads(json.dumps(result, default=float)))
    return result
