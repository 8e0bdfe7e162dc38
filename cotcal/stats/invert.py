"""Solve a response-surface fit for the factor settings that give a target response."""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from cotcal.errors import ConfigError, StatsError
from cotcal.stats.rsm import RSMFit

__all__ = ["Solution", "invert_rsm", "reachable_range"]

_N_RANDOM_STARTS = 24
#: Up to this many free factors the box extremes are found exactly, face by face (3^k solves).
_MAX_FACE_FACTORS = 8
_SEED = 20260714


@dataclass(frozen=True)
class Solution:
    """Settings on the level set ``predicted == target``.

    Attributes
    ----------
    solution : dict of str -> float
        Natural value of every factor (model order).
    coded : dict of str -> float
        The same point in coded units.
    predicted : float
        Model prediction at the point (equals ``target`` to solver precision).
    target : float
    reachable : tuple of float
        ``(min, max)`` of the prediction over the search box (with ``fixed`` factors pinned).
    """

    solution: dict[str, float]
    coded: dict[str, float]
    predicted: float
    target: float
    reachable: tuple[float, float]


def _coded_bounds(
    fit: RSMFit, bounds: Mapping[str, tuple[float, float]] | None
) -> dict[str, tuple[float, float]]:
    bounds = dict(bounds or {})
    unknown = [name for name in bounds if name not in fit.factors]
    if unknown:
        raise ConfigError(
            f"bounds given for {', '.join(unknown)}, which is not a model factor; "
            f"factors: {', '.join(fit.factors)}"
        )
    coded: dict[str, tuple[float, float]] = {}
    for name in fit.factors:
        if name not in bounds:
            coded[name] = (-1.0, 1.0)
            continue
        low, high = (float(v) for v in bounds[name])
        if not (np.isfinite(low) and np.isfinite(high)) or low >= high:
            raise ConfigError(
                f"bounds for {name!r} must be two finite natural values LOW < HIGH, "
                f"found ({low!r}, {high!r})"
            )
        ends = sorted(float(v) for v in fit.coding[name].code([low, high]))
        coded[name] = (ends[0], ends[1])
    return coded


def _coded_fixed(
    fit: RSMFit, fixed: Mapping[str, float] | None, box: dict[str, tuple[float, float]]
) -> dict[str, float]:
    fixed = dict(fixed or {})
    unknown = [name for name in fixed if name not in fit.factors]
    if unknown:
        raise ConfigError(
            f"cannot fix {', '.join(unknown)}: not a model factor; factors: "
            f"{', '.join(fit.factors)}"
        )
    coded: dict[str, float] = {}
    for name, value in fixed.items():
        value = float(value)
        x = float(fit.coding[name].code(value))
        low, high = box[name]
        if not np.isfinite(x) or x < low - 1e-9 or x > high + 1e-9:
            natural_low, natural_high = sorted(
                float(v) for v in fit.coding[name].decode([low, high])
            )
            raise ConfigError(
                f"fixed value {name}={value:g} lies outside the search range "
                f"[{natural_low:g}, {natural_high:g}]; pick a value inside it or widen the bounds"
            )
        coded[name] = float(np.clip(x, low, high))
    return coded


class _Problem:
    """The prediction as a function of the free coded factors only."""

    def __init__(self, fit: RSMFit, fixed_coded: dict[str, float]):
        self.fit = fit
        self.free = [i for i, name in enumerate(fit.factors) if name not in fixed_coded]
        self.base = np.zeros(len(fit.factors))
        for i, name in enumerate(fit.factors):
            if name in fixed_coded:
                self.base[i] = fixed_coded[name]
        self.b0 = fit.coefficients["1"]
        self.b = fit.linear
        self.B = fit.quadratic_matrix

    def full(self, z: np.ndarray) -> np.ndarray:
        x = self.base.copy()
        x[self.free] = z
        return x

    def value(self, z: np.ndarray) -> float:
        x = self.full(z)
        return float(self.b0 + self.b @ x + x @ self.B @ x)

    def gradient(self, z: np.ndarray) -> np.ndarray:
        x = self.full(z)
        return (self.b + 2.0 * self.B @ x)[self.free]


def _starts(lower: np.ndarray, upper: np.ndarray) -> list[np.ndarray]:
    centre = np.clip(np.zeros_like(lower), lower, upper)
    points = [centre]
    rng = np.random.default_rng(_SEED)
    points.extend(rng.uniform(lower, upper) for _ in range(_N_RANDOM_STARTS))
    return points


def _extreme(problem: _Problem, lower, upper, sign: float) -> tuple[float, np.ndarray]:
    """Minimum of ``sign * prediction`` over the box; returns (prediction, z).

    Exact for a quadratic: the optimum over a box lies at a stationary point of the quadratic
    restricted to some face (each free factor at its lower bound, its upper bound, or free), so
    every face's stationary point inside the box is evaluated: 3^k tiny linear solves (81 for
    the paper's four factors, ~1 ms). Multistart L-BFGS-B (25 starts, ~0.3 s) only beyond
    :data:`_MAX_FACE_FACTORS` factors."""
    if len(lower) > _MAX_FACE_FACTORS:
        return _extreme_multistart(problem, lower, upper, sign)
    free = np.asarray(problem.free)
    b_lin = problem.b + 2.0 * problem.B @ problem.base  # gradient at base, over all factors
    quad = problem.B[np.ix_(free, free)]
    lin = b_lin[free]
    best_value, best_z = np.inf, None
    for choice in itertools.product((0, 1, 2), repeat=len(free)):
        state = np.asarray(choice)
        z = np.where(state == 0, lower, upper).astype(float)
        moving = state == 2
        if moving.any():
            fixed = ~moving
            # d/dz_m of z·Bz + lin·z = 0 on the face: 2 B_mm z_m = −(lin_m + 2 B_mf z_f)
            rhs = -(lin[moving] + 2.0 * quad[np.ix_(moving, fixed)] @ z[fixed])
            z_m = np.linalg.lstsq(2.0 * quad[np.ix_(moving, moving)], rhs, rcond=None)[0]
            if np.any(z_m < lower[moving] - 1e-12) or np.any(z_m > upper[moving] + 1e-12):
                continue
            z[moving] = z_m
        value = sign * problem.value(z)
        if value < best_value:
            best_value, best_z = value, z
    return sign * best_value, best_z


def _extreme_multistart(problem: _Problem, lower, upper, sign: float) -> tuple[float, np.ndarray]:
    best_value, best_z = np.inf, None
    box = list(zip(lower, upper, strict=True))
    for start in _starts(lower, upper):
        result = optimize.minimize(
            lambda z: sign * problem.value(z),
            start,
            jac=lambda z: sign * problem.gradient(z),
            bounds=box,
            method="L-BFGS-B",
        )
        z = np.clip(result.x, lower, upper)
        value = sign * problem.value(z)
        if value < best_value:
            best_value, best_z = value, z
    return sign * best_value, best_z


def reachable_range(
    fit: RSMFit,
    fixed: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> tuple[float, float]:
    """Minimum and maximum prediction over the coded box (``fixed`` factors pinned)."""
    box = _coded_bounds(fit, bounds)
    problem = _Problem(fit, _coded_fixed(fit, fixed, box))
    if not problem.free:
        value = problem.value(np.zeros(0))
        return value, value
    lower = np.array([box[fit.factors[i]][0] for i in problem.free])
    upper = np.array([box[fit.factors[i]][1] for i in problem.free])
    return _extreme(problem, lower, upper, 1.0)[0], _extreme(problem, lower, upper, -1.0)[0]


def invert_rsm(
    fit: RSMFit,
    target: float,
    fixed: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
) -> Solution:
    """Point nearest the design centre whose predicted response equals ``target``.

    Minimises the coded distance ``||x||`` subject to ``fit.predict_coded(x) == target`` and
    ``x`` inside the box, with SLSQP from several starts (the centre, random points and a
    feasible point found by bisection between the box's minimum and maximum), keeping the
    feasible result with the smallest coded norm.

    Parameters
    ----------
    fit : RSMFit
    target : float
        Target response, response units (e.g. 47.46 degrees of repose angle).
    fixed : mapping of str -> float, optional
        Factors pinned at natural values (they must lie inside the search box).
    bounds : mapping of str -> (float, float), optional
        Natural search range per factor; default: the coded box [−1, 1] (the design levels).

    Returns
    -------
    Solution

    Raises
    ------
    StatsError
        When the target lies outside the reachable range of the prediction inside the box
        (the message gives that range).
    ConfigError
        Unknown factor names, bad bounds or a fixed value outside the box.
    """
    target = float(target)
    if not np.isfinite(target):
        raise ConfigError(f"target must be a finite number, found {target!r}")
    box = _coded_bounds(fit, bounds)
    fixed_coded = _coded_fixed(fit, fixed, box)
    problem = _Problem(fit, fixed_coded)
    lower = np.array([box[fit.factors[i]][0] for i in problem.free])
    upper = np.array([box[fit.factors[i]][1] for i in problem.free])
    if problem.free:
        low_value, low_z = _extreme(problem, lower, upper, 1.0)
        high_value, high_z = _extreme(problem, lower, upper, -1.0)
    else:
        low_value = high_value = problem.value(np.zeros(0))
        low_z = high_z = np.zeros(0)
    span = max(high_value - low_value, abs(target), 1.0)
    tolerance = 1e-7 * span
    if target < low_value - tolerance or target > high_value + tolerance:
        pinned = (
            f" with {', '.join(f'{k}={v:g}' for k, v in (fixed or {}).items())} fixed"
            if fixed
            else ""
        )
        raise StatsError(
            f"target {target:g} for {fit.response!r} cannot be reached inside the search box"
            f"{pinned}: the model predicts between {low_value:.6g} and {high_value:.6g} there; "
            "widen the bounds, free a fixed factor, or extend the design"
        )
    candidates: list[np.ndarray] = []
    if problem.free:
        # A guaranteed feasible point: bisection on the segment between the box extremes.
        t_low, t_high = 0.0, 1.0
        for _ in range(200):
            middle = 0.5 * (t_low + t_high)
            value = problem.value(low_z + middle * (high_z - low_z))
            t_low, t_high = (middle, t_high) if value < target else (t_low, middle)
        bisected = low_z + 0.5 * (t_low + t_high) * (high_z - low_z)
        candidates.append(bisected)
        constraint = {
            "type": "eq",
            "fun": lambda z: problem.value(z) - target,
            "jac": lambda z: problem.gradient(z),
        }
        for start in [*_starts(lower, upper), bisected]:
            result = optimize.minimize(
                lambda z: float(z @ z),
                start,
                jac=lambda z: 2.0 * z,
                bounds=list(zip(lower, upper, strict=True)),
                constraints=[constraint],
                method="SLSQP",
                options={"maxiter": 500, "ftol": 1e-12},
            )
            candidates.append(np.clip(result.x, lower, upper))
    else:
        candidates.append(np.zeros(0))
    feasible = [z for z in candidates if abs(problem.value(z) - target) <= tolerance]
    if not feasible:  # cannot happen when the target is in range, kept as a clear failure
        raise StatsError(
            f"the optimiser found no point with predicted {fit.response!r} = {target:g} "
            f"(reachable range {low_value:.6g}..{high_value:.6g})"
        )
    best = min(feasible, key=lambda z: float(problem.full(z) @ problem.full(z)))
    coded_point = problem.full(best)
    natural_point = [
        float(fit.coding[name].decode(coded_point[i])) for i, name in enumerate(fit.factors)
    ]
    return Solution(
        solution=dict(zip(fit.factors, natural_point, strict=True)),
        coded={name: float(coded_point[i]) for i, name in enumerate(fit.factors)},
        predicted=problem.value(best),
        target=target,
        reachable=(float(low_value), float(high_value)),
    )
