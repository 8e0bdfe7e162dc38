"""The sequential strategy's surrogate: replicate groups as point means, stochastic kriging (a GP on
the means, each with noise σ²/n), LCB batches with kriging-believer fantasies. The family and its
credible ranges: :mod:`cotcal.calibrate.family`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from cotcal.calibrate.evaluator import FACTORS, RESPONSE


@dataclass(frozen=True)
class SequentialSettings:
    target: float
    bounds: dict[str, tuple[float, float]]
    tolerance_pct: float = 2.0
    n_initial: int = 8
    replicates: int = 8
    batch_size: int = 2
    verify_chunk: int = 40
    min_verify_chunk: int = 4
    max_verify: int = 2000
    max_runs: int = 3000
    explore_runs: int | None = None
    confidence: float = 0.95
    kappa: float = 1.0
    seed: int = 0
    n_candidates: int = 4096
    #: the target's own standard error, degrees (a twin's target is a mean of runs); 0 = exact
    target_sd: float = 0.0

    @property
    def tolerance_deg(self) -> float:
        return self.tolerance_pct / 100 * self.target

    @property
    def exploration_budget(self) -> int:
        """Runs after which verification starts at the best candidate even if the GP is unsure."""
        return self.explore_runs if self.explore_runs is not None else max(
            self.max_runs // 4, self.n_initial * self.replicates)


@dataclass(frozen=True)
class PointData:
    """Successful runs grouped by design point: unit-cube position, mean, count, variance."""

    labels: list[str]
    x: np.ndarray
    mean: np.ndarray
    n: np.ndarray
    var: np.ndarray

    @property
    def pooled_var(self) -> float:
        """Within-point variance pooled over the points with ≥ 2 runs (NaN if none)."""
        dof = np.maximum(self.n - 1, 0)
        return float(np.sum(dof * np.nan_to_num(self.var)) / dof.sum()) if dof.sum() else math.nan


def group_points(runs: list[dict], bounds) -> PointData:
    ok = [r for r in runs if r.get("status") == "ok" and np.isfinite(r.get(RESPONSE, np.nan))]
    order: dict[str, list[dict]] = {}
    for r in ok:
        order.setdefault(str(r["point"]), []).append(r)
    labels = list(order)
    x = natural_to_unit([order[k][0] for k in labels], bounds) if labels else np.empty((0, len(FACTORS)))
    ys = [np.array([r[RESPONSE] for r in order[k]], float) for k in labels]
    return PointData(labels, x, np.array([y.mean() for y in ys]), np.array([y.size for y in ys]),
                     np.array([y.var(ddof=1) if y.size > 1 else np.nan for y in ys]))


@functools.cache
def _blas_controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def one_blas_thread():
    """A context with BLAS on one thread. The GP's matrices are tens of points across: a second
    BLAS thread costs more than it gives (a sequential unit campaign: 21 s → 14 s), and the cores
    belong to the LIGGGHTS runs beside it. Built once (probing the libraries takes ~5 ms)."""
    return _blas_controller().limit(limits=1, user_api="blas")


class Surrogate:
    """GP on the unit cube over point means: Matérn-5/2 (ARD) × constant, each mean with its own
    noise variance (``noise_var``, deg²) plus a small fitted white term for lack of fit."""

    def __init__(self, x: np.ndarray, y: np.ndarray, noise_var: np.ndarray, seed: int, kernel=None):
        """Fit hyper-parameters, or reuse ``kernel`` as fitted (batch fantasies)."""
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        if kernel is None:
            kernel = (ConstantKernel(1.0, (1e-2, 1e2))
                      * Matern(length_scale=np.full(x.shape[1], 0.5), length_scale_bounds=(0.05, 20.0),
                               nu=2.5)
                      + WhiteKernel(1e-3, (1e-6, 0.5)))
            optimizer = "fmin_l_bfgs_b"
        else:
            optimizer = None
        # normalize_y=True fits y / std(y): the per-point noise must be scaled the same way
        scale = float(np.std(y)) or 1.0
        self.gp = GaussianProcessRegressor(kernel=kernel, alpha=np.asarray(noise_var, float) / scale**2,
                                           normalize_y=True, n_restarts_optimizer=2,
                                           random_state=seed, optimizer=optimizer)
        with warnings.catch_warnings(), one_blas_thread():
            # a factor with no effect drives its length scale to the bound: informative, not a fault
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.gp.fit(x, y)
        self.x, self.y, self.noise_var = x, y, np.asarray(noise_var, float)

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean response and the sd of the *mean* (the white lack-of-fit term removed), degrees."""
        with one_blas_thread():
            mean, sd = self.gp.predict(x, return_std=True)
        return mean, np.sqrt(np.maximum(sd**2 - self.white_sd**2, 1e-12))

    @property
    def white_sd(self) -> float:
        """Scatter of the point means about the smooth surface beyond their own noise, degrees."""
        return math.sqrt(self.gp.kernel_.k2.noise_level) * float(self.gp._y_train_std)


K_INDEX = FACTORS.index("cohesion_energy_density")


SINKING = "sank"  # the repose test's failure reason when contacts collapse


#: Sinking is a matter of chance near the ceiling (a twin's truth at k = 1100 J/m³: 2 of 206
#: runs sank, 1 %; above 1150: 1 in 4). The ceiling is where it becomes the rule for a fair share
#: of runs: the smallest sunk k above which at least this fraction of the runs sank.
SINKING_SHARE = 0.2


def cohesion_ceiling(runs: list[dict], bounds) -> float:
    """Unit-cube cohesion just below the smallest k of a sunk run above which at least
    :data:`SINKING_SHARE` of all runs sank (1.0 if none, or if the cohesion is held fixed). A
    single unlucky run at k no longer closes everything above it to the search."""
    lo, hi = bounds["cohesion_energy_density"]
    if hi <= lo:
        return 1.0
    tried = [(float(r["cohesion_energy_density"]),
              r.get("status") != "ok" and SINKING in str(r.get("reason", ""))) for r in runs
             if r.get("cohesion_energy_density") is not None]
    for k in sorted(k for k, sank in tried if sank):
        above = [sank for kk, sank in tried if kk >= k]
        if sum(above) >= SINKING_SHARE * len(above):
            return 0.98 * (k - lo) / (hi - lo)
    return 1.0


def active_factors(bounds: dict[str, tuple[float, float]]) -> np.ndarray:
    """Mask of the factors searched (LOW < HIGH); the others are held at their one value."""
    return np.array([bounds[f][1] > bounds[f][0] for f in FACTORS])


def embed(u_active: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Unit-cube points over the searched factors → full unit-cube points (0 where fixed)."""
    u_active = np.atleast_2d(u_active)
    full = np.zeros((u_active.shape[0], active.size))
    full[:, active] = u_active
    return full


def unit_to_natural(u: np.ndarray, bounds: dict[str, tuple[float, float]]) -> list[dict]:
    lo = np.array([bounds[f][0] for f in FACTORS])
    hi = np.array([bounds[f][1] for f in FACTORS])
    x = lo + np.atleast_2d(u) * (hi - lo)
    return [{f: float(round(v, 6)) for f, v in zip(FACTORS, row, strict=True)} for row in x]


def natural_to_unit(rows: list[dict], bounds) -> np.ndarray:
    """Natural → unit cube; a fixed factor (LOW = HIGH) maps to 0."""
    lo = np.array([bounds[f][0] for f in FACTORS])
    hi = np.array([bounds[f][1] for f in FACTORS])
    width = np.where(hi > lo, hi - lo, 1.0)
    return (np.array([[r[f] for f in FACTORS] for r in rows], float) - lo) / width


def propose_batch(surrogate: Surrogate, candidates: np.ndarray, settings: SequentialSettings,
                  noise_var: float) -> np.ndarray:
    """``batch_size`` points minimising |μ − T| − κσ, refitting on believed values in between."""
    chosen = []
    xs, ys, alpha = surrogate.x.copy(), surrogate.y.copy(), surrogate.noise_var.copy()
    model = surrogate
    for _ in range(settings.batch_size):
        mean, sd = model.predict(candidates)
        score = np.abs(mean - settings.target) - settings.kappa * sd
        best = int(np.argmin(score))
        chosen.append(candidates[best])
        # kriging believer: pretend the mean was observed, with the noise a new point will have
        xs = np.vstack([xs, candidates[best]])
        ys = np.append(ys, mean[best])
        alpha = np.append(alpha, noise_var / settings.replicates)
        candidates = np.delete(candidates, best, axis=0)
        model = Surrogate(xs, ys, alpha, settings.seed, kernel=surrogate.gp.kernel_)
    return np.array(chosen)
