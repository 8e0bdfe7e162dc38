"""Sequential, surrogate-based calibration of the repose factors (``--strategy sequential``).

The paper's protocol costs ~470 LIGGGHTS runs. Here:

1. a space-filling start (scaled Latin hypercube over the case's factor box, ``n_initial`` runs);
2. a Gaussian-process surrogate (scikit-learn; Matérn-5/2 with one length scale per factor plus a
   white-noise term, because replicate angles scatter by several degrees) proposes a batch of
   ``batch_size`` points, chosen by the lower confidence bound on the distance to the target,
   ``|μ(x) − T| − κ σ(x)``, with "kriging believer" fantasies so a batch does not collapse on one
   point; the batch runs in parallel;
3. once the surrogate's prediction at the proposed solution is within the tolerance, a
   verification batch (``verify_replicates`` fresh seeds) runs there; the campaign ends when the
   replicate mean is within the tolerance, else those runs join the data and the loop goes on;
4. if even the optimistic bound max μ + 2σ over the whole box stays below the target (or min μ − 2σ
   above it), the target is declared unreachable with that evidence — parameters are never pushed
   past the case's physical box.

Reported: the proposed solution, the family of parameter sets the surrogate predicts within the
tolerance (a manifold, not a point) and a credible range per factor (5–95 % of that family).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cotcal.errors import StatsError
from cotcal.workspace import CampaignLock, write_json_atomic

FACTORS = ("restitution", "rolling_friction", "static_friction", "cohesion_energy_density")
RESPONSE = "repose_angle_deg"
#: Seed indices of sequential runs start here (fresh seeds, apart from the paper strategy's).
SEED_OFFSET = 5000

Evaluator = Callable[[str, list[dict]], list[dict]]


@dataclass(frozen=True)
class SequentialSettings:
    target: float
    bounds: dict[str, tuple[float, float]]
    tolerance_pct: float = 2.0
    n_initial: int = 10
    batch_size: int = 2
    verify_replicates: int = 4
    max_runs: int = 40
    kappa: float = 1.0
    seed: int = 0
    n_candidates: int = 4096


class Surrogate:
    """GP on the unit cube: Matérn-5/2 (ARD) × constant + white noise, normalised targets."""

    def __init__(self, x: np.ndarray, y: np.ndarray, seed: int, kernel=None):
        """Fit hyper-parameters, or reuse ``kernel`` as fitted (batch fantasies)."""
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        if kernel is None:
            kernel = (ConstantKernel(1.0, (1e-2, 1e2))
                      * Matern(length_scale=np.full(x.shape[1], 0.5), length_scale_bounds=(0.05, 20.0),
                               nu=2.5)
                      + WhiteKernel(0.1, (1e-4, 1.0)))
            optimizer = "fmin_l_bfgs_b"
        else:
            optimizer = None
        self.gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, n_restarts_optimizer=2,
                                           random_state=seed, optimizer=optimizer)
        with warnings.catch_warnings():
            # a factor with no effect drives its length scale to the bound: informative, not a fault
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.gp.fit(x, y)

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean response and the sd of the *mean* (the white-noise part removed), degrees."""
        mean, sd = self.gp.predict(x, return_std=True)
        return mean, np.sqrt(np.maximum(sd**2 - self.noise_sd**2, 1e-12))

    @property
    def noise_sd(self) -> float:
        """Replicate scatter the GP attributes to noise, in response units."""
        # normalize_y=True: the kernel works on y / std(y); _y_train_std undoes that scaling
        return math.sqrt(self.gp.kernel_.k2.noise_level) * float(self.gp._y_train_std)


K_INDEX = FACTORS.index("cohesion_energy_density")
SINKING = "sank"  # the repose test's failure reason when contacts collapse


def _cohesion_ceiling(runs: list[dict], bounds) -> float:
    """Unit-cube cohesion below the smallest k whose run failed by sinking (1.0 if none)."""
    lo, hi = bounds["cohesion_energy_density"]
    sunk = [r["cohesion_energy_density"] for r in runs
            if r.get("status") != "ok" and SINKING in str(r.get("reason", ""))]
    return min([1.0] + [0.98 * (k - lo) / (hi - lo) for k in sunk])


def _unit_to_natural(u: np.ndarray, bounds: dict[str, tuple[float, float]]) -> list[dict]:
    lo = np.array([bounds[f][0] for f in FACTORS])
    hi = np.array([bounds[f][1] for f in FACTORS])
    x = lo + np.atleast_2d(u) * (hi - lo)
    return [{f: float(round(v, 6)) for f, v in zip(FACTORS, row, strict=True)} for row in x]


def _natural_to_unit(rows: list[dict], bounds) -> np.ndarray:
    lo = np.array([bounds[f][0] for f in FACTORS])
    hi = np.array([bounds[f][1] for f in FACTORS])
    return (np.array([[r[f] for f in FACTORS] for r in rows], float) - lo) / (hi - lo)


def propose_batch(surrogate: Surrogate, candidates: np.ndarray, x: np.ndarray, y: np.ndarray,
                  settings: SequentialSettings) -> np.ndarray:
    """``batch_size`` points minimising |μ − T| − κσ, refitting on believed values in between."""
    chosen = []
    xs, ys = x.copy(), y.copy()
    model = surrogate
    for _ in range(settings.batch_size):
        mean, sd = model.predict(candidates)
        score = np.abs(mean - settings.target) - settings.kappa * sd
        best = int(np.argmin(score))
        chosen.append(candidates[best])
        xs = np.vstack([xs, candidates[best]])
        ys = np.append(ys, mean[best])  # kriging believer: pretend the mean was observed
        candidates = np.delete(candidates, best, axis=0)
        model = Surrogate(xs, ys, settings.seed, kernel=surrogate.gp.kernel_)
    return np.array(chosen)


def consistent_family(surrogate: Surrogate, candidates: np.ndarray, settings: SequentialSettings):
    """Candidates whose predicted mean lies within the tolerance of the target."""
    mean, sd = surrogate.predict(candidates)
    tol = settings.tolerance_pct / 100 * settings.target
    keep = np.abs(mean - settings.target) <= tol
    return candidates[keep], mean[keep], sd[keep]


def run_sequential(out: Path, evaluate: Evaluator, settings: SequentialSettings) -> dict:
    """Run the loop in ``out`` (resumable: every run goes through the point store)."""
    from scipy.stats import qmc

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng_candidates = qmc.Sobol(d=len(FACTORS), seed=settings.seed + 1).random(settings.n_candidates)
    tol = settings.tolerance_pct / 100 * settings.target
    runs: list[dict] = []
    history: list[dict] = []
    next_seed = SEED_OFFSET + 100 * settings.seed
    start = time.monotonic()

    def evaluate_rows(stage: str, params: list[dict]) -> list[dict]:
        nonlocal next_seed
        rows = []
        for i, p in enumerate(params):
            rows.append({**p, "stage": stage, "point": f"{stage}-{len(runs) + i}",
                         "replicate": next_seed})
            next_seed += 1
        done = evaluate(stage, rows)
        runs.extend(done)
        return done

    with CampaignLock(out):
        lhs = qmc.LatinHypercube(d=len(FACTORS), seed=settings.seed).random(settings.n_initial)
        evaluate_rows("initial", _unit_to_natural(lhs, settings.bounds))
        status, solution, verification = "budget_exhausted", None, None
        evidence: dict = {}
        all_candidates = rng_candidates
        while True:
            # Runs whose contacts collapsed (spheres sinking into each other) mark the physical
            # ceiling of the cohesion: candidates at or above it are dropped, never pushed.
            ceiling = _cohesion_ceiling(runs, settings.bounds)
            rng_candidates = all_candidates[all_candidates[:, K_INDEX] < ceiling]
            ok = [r for r in runs if r.get("status") == "ok" and np.isfinite(r.get(RESPONSE, np.nan))]
            if len(ok) < 4:
                if settings.max_runs - len(runs) >= settings.batch_size and len(rng_candidates):
                    extra = qmc.LatinHypercube(d=len(FACTORS), seed=settings.seed + len(runs)).random(
                        max(settings.batch_size, 4 - len(ok)))
                    extra[:, K_INDEX] *= ceiling  # inside the feasible part of the box
                    evaluate_rows("initial", _unit_to_natural(extra, settings.bounds))
                    continue
                _write_outputs(out, runs, {"status": "failed", "target_deg": settings.target,
                                           "tolerance_pct": settings.tolerance_pct})
                raise StatsError(f"only {len(ok)} successful repose runs; cannot fit a surrogate "
                                 f"(see {out}/runs.csv for the failures)")
            x = _natural_to_unit(ok, settings.bounds)
            y = np.array([r[RESPONSE] for r in ok], float)
            model = Surrogate(x, y, settings.seed)
            mean, sd = model.predict(rng_candidates)
            evidence = {"max_upper_bound_deg": float(np.max(mean + 2 * sd)),
                        "min_lower_bound_deg": float(np.min(mean - 2 * sd)),
                        "max_predicted_deg": float(np.max(mean)),
                        "best_observed_deg": float(y[np.argmin(np.abs(y - settings.target))]),
                        "max_observed_deg": float(np.max(y)),
                        "noise_sd_deg": model.noise_sd}
            evidence["cohesion_ceiling"] = float(
                settings.bounds["cohesion_energy_density"][0] + ceiling * np.diff(
                    settings.bounds["cohesion_energy_density"])[0])
            history.append({"runs": len(runs), **evidence})
            if evidence["max_upper_bound_deg"] < settings.target - tol or \
                    evidence["min_lower_bound_deg"] > settings.target + tol:
                status = "target_unreachable"
                best = int(np.argmin(np.abs(mean - settings.target)))
                solution = {"params": _unit_to_natural(rng_candidates[best], settings.bounds)[0],
                            "predicted": float(mean[best]), "predicted_sd": float(sd[best])}
                break
            remaining = settings.max_runs - len(runs)
            close = np.abs(mean - settings.target) <= tol / 2
            if close.any() and remaining >= settings.verify_replicates:
                pick = int(np.flatnonzero(close)[np.argmin(sd[close])])
                params = _unit_to_natural(rng_candidates[pick], settings.bounds)[0]
                solution = {"params": params, "predicted": float(mean[pick]),
                            "predicted_sd": float(sd[pick])}
                checks = evaluate_rows("verify", [params] * settings.verify_replicates)
                angles = np.array([c.get(RESPONSE, np.nan) for c in checks if c.get("status") == "ok"])
                verification = {"params": params, "angles": angles.tolist(),
                                "mean": float(np.mean(angles)) if len(angles) else math.nan,
                                "sd": float(np.std(angles, ddof=1)) if len(angles) > 1 else math.nan}
                verification["rel_error_pct"] = abs(verification["mean"] - settings.target) \
                    / settings.target * 100
                if len(angles) > 1:
                    from scipy.stats import t as student_t

                    half = float(student_t.ppf(0.975, len(angles) - 1) * verification["sd"]
                                 / math.sqrt(len(angles)))
                    verification["ci95_deg"] = [verification["mean"] - half, verification["mean"] + half]
                    # the criterion is the mean alone; whether n replicates can confirm it
                    # at 95 % is reported beside it, not hidden
                    verification["statistically_confirmed"] = half <= tol
                if len(angles) and verification["rel_error_pct"] <= settings.tolerance_pct:
                    status = "verified"
                    break
                continue
            if remaining < settings.batch_size:
                break
            batch = propose_batch(model, rng_candidates, x, y, settings)
            evaluate_rows("batch", _unit_to_natural(batch, settings.bounds))

        family, fam_mean, _ = consistent_family(model, rng_candidates, settings)
        natural = np.array([[p[f] for f in FACTORS] for p in _unit_to_natural(family, settings.bounds)]) \
            if len(family) else np.empty((0, len(FACTORS)))
        credible = {f: [float(np.percentile(natural[:, i], 5)), float(np.percentile(natural[:, i], 95))]
                    for i, f in enumerate(FACTORS)} if len(natural) else {}
        summary = {
            "strategy": "sequential", "status": status, "target_deg": settings.target,
            "tolerance_pct": settings.tolerance_pct, "solution": solution, "verification": verification,
            "family": {"n_candidates": int(settings.n_candidates), "n_consistent": int(len(family)),
                       "credible_range_5_95": credible,
                       "examples": [dict(zip(FACTORS, row, strict=True)) for row in natural[:10].tolist()]},
            "evidence": evidence, "history": history,
            "runs": {"total": len(runs), "failed": sum(1 for r in runs if r.get("status") != "ok"),
                     "reused": sum(1 for r in runs if r.get("cached"))},
            "wall_s": round(time.monotonic() - start, 1),
            "settings": {k: v for k, v in settings.__dict__.items() if k != "bounds"},
            "bounds": {f: list(settings.bounds[f]) for f in FACTORS},
        }
        noise = evidence.get("noise_sd_deg", math.nan)
        if verification and math.isfinite(verification.get("sd", math.nan)):
            noise = max(noise, verification["sd"])  # the GP under-estimates scatter on few runs
        if status == "verified" and "ci95_deg" in verification and not verification["statistically_confirmed"]:
            summary["warnings"] = [
                f"verified by the mean of {len(verification['angles'])} replicates "
                f"({verification['mean']:.2f}°), but their 95 % interval "
                f"{verification['ci95_deg'][0]:.1f}–{verification['ci95_deg'][1]:.1f}° "
                f"is wider than ±{tol:.2f}°: with a seed scatter of {noise:.1f}° this is provisional"]
        needed = math.ceil((1.96 * noise / tol) ** 2) if noise and math.isfinite(noise) else None
        summary["replicates_needed_for_tolerance"] = needed
        if status == "budget_exhausted" and needed is not None and needed > settings.max_runs:
            status = summary["status"] = "noise_limited"
            summary["message"] = (
                f"the run-to-run scatter of the angle ({noise:.1f}° sd: GP noise or verification replicates) "
                f"is larger than the "
                f"tolerance allows: confirming a mean within ±{tol:.2f}° at 95 % needs about {needed} "
                f"replicates at one point, more than the budget of {settings.max_runs} runs. The proposed "
                "solution and the consistent family stand as estimates; reduce the test's noise (larger "
                "sample, more views) or raise --max-runs / --tolerance")
        if status == "verified":
            summary["calibrated"] = {f"residue-residue.{f}": v for f, v in solution["params"].items()}
        if status == "target_unreachable":
            summary["message"] = (
                f"target {settings.target}° is out of reach inside the factor box: the surrogate's "
                f"optimistic bound (mean + 2 sd) peaks at {evidence['max_upper_bound_deg']:.1f}° and the "
                f"largest observed angle is {evidence['max_observed_deg']:.1f}° (box: "
                + ", ".join(f"{f} {lo:g}–{hi:g}" for f, (lo, hi) in settings.bounds.items()) + ")")
        _write_outputs(out, runs, summary)
    return summary


def _write_outputs(out: Path, runs: list[dict], summary: dict) -> None:
    import pandas as pd

    pd.DataFrame(runs).to_csv(out / "runs.csv", index=False)
    write_json_atomic(out / "summary.json", json.loads(json.dumps(summary, default=float)))
    try:
        _plot(out, runs, summary)
        summary["plots"] = {"progress": "sequential.png"}
        write_json_atomic(out / "summary.json", json.loads(json.dumps(summary, default=float)))
    except ImportError:
        pass


def _plot(out: Path, runs: list[dict], summary: dict) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    colors = {"initial": "tab:blue", "batch": "tab:orange", "verify": "tab:green"}
    for i, r in enumerate(runs):
        if r.get("status") == "ok":
            ax.scatter(i + 1, r[RESPONSE], color=colors.get(r["stage"], "k"), s=18)
    for stage, color in colors.items():
        ax.scatter([], [], color=color, label=stage)
    target, tol = summary["target_deg"], summary["tolerance_pct"] / 100 * summary["target_deg"]
    ax.axhspan(target - tol, target + tol, color="tab:green", alpha=0.15, label=f"target ±{summary['tolerance_pct']} %")
    ax.axhline(target, color="tab:green", lw=1)
    ax.set_xlabel("LIGGGHTS run")
    ax.set_ylabel("angle of repose [°]")
    ax.set_title(f"sequential calibration: {summary['status']}")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "sequential.png", dpi=110)


def run_sequential_repose(case, out: Path, runner_settings, *, executor, progress: bool = True,
                          seed: int = 0, max_runs: int = 40, tolerance_pct: float = 2.0,
                          n_initial: int | None = None, verify_replicates: int = 4) -> dict:
    """``cotcal calibrate repose --strategy sequential``: the loop above on real LIGGGHTS runs.

    Factor box and target come from the case's ``[tests.repose]`` (the same box the paper
    strategy uses), runs go through the resumable point store in ``out/runs``.
    """
    from cotcal.calibrate_repose import LiggghtsEvaluator
    from cotcal.vtests import repose

    test = repose.test_config(case)
    bounds = {f: tuple(getattr(test.factors, f)) for f in FACTORS}
    repose.check_cohesion(case, list(bounds["cohesion_energy_density"]), test, "cohesion range")
    batch = max(1, getattr(executor, "workers", 1))
    settings = SequentialSettings(
        target=test.target_angle_deg, bounds=bounds, tolerance_pct=tolerance_pct,
        # 2k + 2 space-filling runs, but never more than half the budget
        n_initial=n_initial or max(min(2 * len(FACTORS) + 2, max_runs // 2), batch), batch_size=batch,
        verify_replicates=verify_replicates, max_runs=max_runs, seed=seed)
    evaluate = LiggghtsEvaluator(case, Path(out), runner_settings, executor, progress=progress)
    return run_sequential(Path(out), evaluate, settings)


def print_summary(summary: dict, echo) -> None:
    """Human-readable lines of a sequential campaign."""
    runs = summary["runs"]
    echo(f"sequential calibration: {summary['status']} after {runs['total']} LIGGGHTS runs "
         f"({runs['failed']} failed, {runs['reused']} reused), {summary['wall_s']} s")
    if summary.get("solution"):
        params = ", ".join(f"{k} = {v:.4g}" for k, v in summary["solution"]["params"].items())
        echo(f"  proposed: {params} (predicted {summary['solution']['predicted']:.2f}°)")
    ver = summary.get("verification")
    if ver:
        echo(f"  verification: {ver['mean']:.2f}° over {len(ver['angles'])} runs "
             f"(error {ver['rel_error_pct']:.2f} %, target {summary['target_deg']}°)")
    fam = summary["family"]
    echo(f"  parameter sets predicted within ±{summary['tolerance_pct']} %: {fam['n_consistent']} of "
         f"{fam['n_candidates']} candidates")
    for name, (lo, hi) in fam["credible_range_5_95"].items():
        echo(f"    {name}: {lo:.4g} … {hi:.4g}")
    echo(f"  replicate noise (GP): {summary['evidence'].get('noise_sd_deg', float('nan')):.2f}°")
    for warning in summary.get("warnings", []):
        echo(f"  warning: {warning}")
    if summary.get("message"):
        echo(f"  {summary['message']}")
