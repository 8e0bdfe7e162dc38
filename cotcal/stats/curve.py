"""One-factor calibration curves: fit ``y = a0 + a1 x + a2 x^2`` and solve it for a target.

This is the single-parameter calibration of Zhang et al. (2026), Eqs. (7)–(14): simulate a
response (rebound height, slide angle, rolling distance) at several values of one contact
parameter, fit a quadratic, and substitute the physically measured response to get the
parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as npoly

from cotcal.errors import StatsError

__all__ = ["CurveFit", "CurveInversion", "fit_polynomial", "invert_curve"]

# A root counts as real when its imaginary part is below this fraction of its magnitude.
_IMAG_TOL = 1e-9


@dataclass(frozen=True)
class CurveFit:
    """Least-squares polynomial ``y = sum_i a_i x^i``.

    Attributes
    ----------
    coefficients : tuple of float, length degree + 1
        ``(a0, a1, a2, ...)``, ascending powers, in units of y / x^i.
    r2 : float
        Coefficient of determination ``1 - SS_res / SS_tot`` (1.0 when the fit is exact).
    x_range : tuple of float
        ``(min, max)`` of the sampled x values.
    n : int
        Number of (x, y) points fitted.
    """

    coefficients: tuple[float, ...]
    r2: float
    x_range: tuple[float, float]
    n: int

    @property
    def degree(self) -> int:
        return len(self.coefficients) - 1

    def predict(self, x):
        """Evaluate the polynomial; ``x`` scalar or array, result of the same shape."""
        values = npoly.polyval(np.asarray(x, dtype=float), np.asarray(self.coefficients))
        return float(values) if np.ndim(values) == 0 else values

    def equation(self, x_name: str = "x", y_name: str = "y", digits: int = 4) -> str:
        """Readable equation, highest power first: ``y = -189.8 x^2 + 262.3 x - 23.67``."""
        parts = []
        for power in range(self.degree, -1, -1):
            coefficient = self.coefficients[power]
            magnitude = f"{abs(coefficient):.{digits}g}"
            term = (
                magnitude
                if power == 0
                else (f"{magnitude} {x_name}" if power == 1 else f"{magnitude} {x_name}^{power}")
            )
            sign = "-" if coefficient < 0 else "+"
            parts.append((sign, term))
        first_sign, first_term = parts[0]
        text = ("-" if first_sign == "-" else "") + first_term
        text += "".join(f" {sign} {term}" for sign, term in parts[1:])
        return f"{y_name} = {text}"


@dataclass(frozen=True)
class CurveInversion:
    """Solution of ``fit.predict(x) == target``.

    Attributes
    ----------
    x : float
        The chosen root: the real root nearest the sampled x range (distance 0 when inside;
        ties broken by distance to the middle of the range).
    roots : tuple of float
        Every real root, sorted ascending.
    extrapolated : bool
        True when ``x`` lies outside ``range`` (the fit is used beyond its data).
    range : tuple of float
        The sampled x range ``(min, max)`` of the fit.
    target : float
        The response value that was solved for.
    """

    x: float
    roots: tuple[float, ...]
    extrapolated: bool
    range: tuple[float, float]
    target: float


def _as_finite_vector(values, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise StatsError(f"{name} must be one-dimensional, found shape {array.shape}")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise StatsError(
            f"{name} contains non-finite values (NaN/inf) at positions {bad.tolist()}; "
            "remove those points (failed runs) before fitting"
        )
    return array


def fit_polynomial(x, y, degree: int = 2) -> CurveFit:
    """Least-squares polynomial fit of y on x.

    Parameters
    ----------
    x : array_like, shape (n,)
        Parameter values (e.g. coefficient of restitution, dimensionless).
    y : array_like, shape (n,)
        Responses in their own units (e.g. rebound height, mm).
    degree : int, default 2
        Polynomial degree, >= 1.

    Returns
    -------
    CurveFit

    Raises
    ------
    StatsError
        Mismatched lengths, NaN/inf values, or fewer distinct x values than degree + 1.

    Examples
    --------
    >>> fit = fit_polynomial([0.0, 1.0, 2.0, 3.0], [1.0, 2.0, 5.0, 10.0])
    >>> [round(a, 6) for a in fit.coefficients]
    [1.0, 0.0, 1.0]
    """
    if not isinstance(degree, int | np.integer) or degree < 1:
        raise StatsError(f"polynomial degree must be an integer >= 1, found {degree!r}")
    x_values = _as_finite_vector(x, "x")
    y_values = _as_finite_vector(y, "y")
    if x_values.shape != y_values.shape:
        raise StatsError(
            f"x and y must have the same length, found {x_values.size} x values and "
            f"{y_values.size} y values"
        )
    distinct = np.unique(x_values).size
    if distinct < degree + 1:
        raise StatsError(
            f"a degree-{degree} polynomial needs at least {degree + 1} distinct x values, "
            f"found {distinct} (n = {x_values.size}); add points or lower the degree"
        )
    coefficients = npoly.polyfit(x_values, y_values, int(degree))
    fitted = npoly.polyval(x_values, coefficients)
    ss_res = float(np.sum((y_values - fitted) ** 2))
    ss_tot = float(np.sum((y_values - y_values.mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
    return CurveFit(
        coefficients=tuple(float(c) for c in coefficients),
        r2=r2,
        x_range=(float(x_values.min()), float(x_values.max())),
        n=int(x_values.size),
    )


def _distance_to_interval(value: float, interval: tuple[float, float]) -> float:
    low, high = interval
    if value < low:
        return low - value
    if value > high:
        return value - high
    return 0.0


def _reachable_range(fit: CurveFit) -> str:
    """Describe the values the polynomial can take (for error messages)."""
    low, high = fit.x_range
    grid = np.linspace(low, high, 201)
    values = npoly.polyval(grid, np.asarray(fit.coefficients))
    text = (
        f"over the sampled range x in [{low:.6g}, {high:.6g}] it spans [{values.min():.6g}, "
        f"{values.max():.6g}]"
    )
    coefficients = np.trim_zeros(np.asarray(fit.coefficients), "b")
    if coefficients.size - 1 == 2:
        a0, a1, a2 = coefficients
        vertex_x = -a1 / (2 * a2)
        vertex_y = a0 + a1 * vertex_x + a2 * vertex_x**2
        bound = "at most" if a2 < 0 else "at least"
        text = f"the fitted parabola is {bound} {vertex_y:.6g} (at x = {vertex_x:.6g}); " + text
    return text


def _real_roots(coefficients: np.ndarray) -> list[float]:
    """Sorted real roots of ``sum c_i x^i`` (ascending coefficients, leading one non-zero).

    Quadratics use the closed form with the cancellation-free formula; a discriminant that
    is negative only by rounding (relative 1e-12) counts as a double root, so a target at the
    vertex of the parabola is still solvable.
    """
    if coefficients.size == 3:
        c, b, a = (float(v) for v in coefficients)
        discriminant = b * b - 4.0 * a * c
        if discriminant < 0.0:
            if discriminant < -1e-12 * max(b * b, abs(4.0 * a * c)):
                return []
            discriminant = 0.0
        q = -0.5 * (b + math.copysign(math.sqrt(discriminant), b))
        roots = [q / a]
        if q != 0.0:
            roots.append(c / q)
        else:
            roots.append(q / a)
        return sorted(roots)
    all_roots = npoly.polyroots(coefficients)
    return sorted(
        float(r.real) for r in all_roots if abs(r.imag) <= _IMAG_TOL * max(1.0, abs(r.real))
    )


def invert_curve(fit: CurveFit, target: float) -> CurveInversion:
    """Solve ``fit.predict(x) == target`` for x.

    Parameters
    ----------
    fit : CurveFit
    target : float
        Measured response, in the units of the fitted y.

    Returns
    -------
    CurveInversion
        The real root nearest the sampled x range and all real roots.

    Raises
    ------
    StatsError
        When no real root exists (the target is outside the reachable response range; the
        message gives that range) or the fitted polynomial is constant.

    Examples
    --------
    >>> fit = fit_polynomial([0.0, 1.0, 2.0, 3.0], [1.0, 2.0, 5.0, 10.0])
    >>> round(invert_curve(fit, 5.0).x, 6)
    2.0
    """
    target = float(target)
    if not np.isfinite(target):
        raise StatsError(f"target must be a finite number, found {target!r}")
    shifted = np.array(fit.coefficients, dtype=float)
    shifted[0] -= target
    scale = np.max(np.abs(fit.coefficients)) or 1.0
    trimmed = shifted.copy()
    while trimmed.size > 1 and abs(trimmed[-1]) <= 1e-14 * scale:
        trimmed = trimmed[:-1]
    if trimmed.size == 1:
        raise StatsError(
            f"the fitted curve is constant ({fit.coefficients[0]:.6g}); it cannot be solved for "
            f"target {target:.6g}; the response does not depend on x in the sampled data"
        )
    real = _real_roots(trimmed)
    if not real:
        raise StatsError(
            f"no real x gives the target {target:.6g}: {_reachable_range(fit)}; check the "
            "target's units or widen the sampled x range so the response brackets the target"
        )
    middle = 0.5 * (fit.x_range[0] + fit.x_range[1])
    chosen = min(real, key=lambda r: (_distance_to_interval(r, fit.x_range), abs(r - middle)))
    return CurveInversion(
        x=chosen,
        roots=tuple(real),
        extrapolated=_distance_to_interval(chosen, fit.x_range) > 0.0,
        range=fit.x_range,
        target=target,
    )
