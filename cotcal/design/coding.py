"""Coded <-> natural units for experimental factors.

A factor is coded linearly::

    x = (X - centre) / half_range,   centre = (low + high) / 2,   half_range = (high - low) / 2

so that the natural value ``low`` is coded −1 and ``high`` is coded +1.  ``low`` and ``high``
are the *levels* −1 and +1, not the minimum and maximum: they may be given in either numerical
order.  ``Factor("X1", 0.51, 0.39)`` is a "reversed" factor (half_range < 0), as in Table 9 of
Zhang et al. (2026) where level −1 of the coefficient of restitution is 0.51 and level +1 is
0.39.  When no explicit levels are given (:meth:`Factor.from_values`), the smaller value is −1.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cotcal.errors import ConfigError

__all__ = ["Factor", "to_coded", "to_natural"]


@dataclass(frozen=True)
class Factor:
    """One experimental factor and its two reference levels.

    Parameters
    ----------
    name : str
        Column / parameter name, e.g. ``"X1_restitution"``.
    low : float
        Natural value coded −1 (natural units of the factor).
    high : float
        Natural value coded +1.  May be smaller than ``low`` (reversed factor).

    Examples
    --------
    >>> Factor("X4", 1.0, 2.0).code(1.75)
    0.5
    >>> Factor("X1", 0.51, 0.39).reversed
    True
    """

    name: str
    low: float
    high: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"factor name must be a non-empty string, found {self.name!r}")
        for label, value in (("low", self.low), ("high", self.high)):
            if not isinstance(value, int | float | np.floating | np.integer) or not math.isfinite(
                float(value)
            ):
                raise ConfigError(
                    f"factor {self.name!r}: level {label} must be a finite number, found "
                    f"{value!r}; give levels as NAME=LOW:HIGH, e.g. {self.name}=0.39:0.51"
                )
        if float(self.low) == float(self.high):
            raise ConfigError(
                f"factor {self.name!r}: levels low and high are both {self.low!r}; the −1 and +1 "
                "levels must differ (give NAME=LOW:HIGH with LOW != HIGH)"
            )
        object.__setattr__(self, "low", float(self.low))
        object.__setattr__(self, "high", float(self.high))

    @classmethod
    def from_values(cls, name: str, values: Iterable[float]) -> Factor:
        """Factor whose −1/+1 levels are the minimum/maximum of ``values`` (ascending coding)."""
        array = np.asarray(list(values), dtype=float)
        finite = array[np.isfinite(array)]
        if finite.size == 0:
            raise ConfigError(f"factor {name!r}: no finite values to derive its levels from")
        low, high = float(finite.min()), float(finite.max())
        if low == high:
            raise ConfigError(
                f"factor {name!r}: every run has the same value {low!r}, so it cannot be coded; "
                "drop it from the factor list or give its levels explicitly"
            )
        return cls(name, low, high)

    @property
    def center(self) -> float:
        """Natural value coded 0."""
        return (self.low + self.high) / 2.0

    @property
    def half_range(self) -> float:
        """Natural units per coded unit; negative for a reversed factor."""
        return (self.high - self.low) / 2.0

    @property
    def reversed(self) -> bool:
        """True when level +1 is numerically smaller than level −1."""
        return self.high < self.low

    @property
    def natural_bounds(self) -> tuple[float, float]:
        """``(min, max)`` of the natural values spanned by the coded interval [−1, 1]."""
        return (min(self.low, self.high), max(self.low, self.high))

    def code(self, natural):
        """Natural value(s) -> coded value(s): a float for a scalar, else an array."""
        coded = (np.asarray(natural, dtype=float) - self.center) / self.half_range
        return float(coded) if coded.ndim == 0 else coded

    def decode(self, coded):
        """Coded value(s) -> natural value(s): a float for a scalar, else an array."""
        natural = np.asarray(coded, dtype=float) * self.half_range + self.center
        return float(natural) if natural.ndim == 0 else natural


def _as_matrix(values, factors: Sequence[Factor], what: str) -> np.ndarray:
    matrix = np.asarray(values, dtype=float)
    if matrix.ndim == 1:
        matrix = matrix.reshape(1, -1) if matrix.size == len(factors) else matrix
    if matrix.ndim != 2 or matrix.shape[1] != len(factors):
        raise ConfigError(
            f"{what} must have one column per factor ({len(factors)}: "
            f"{', '.join(f.name for f in factors)}), found shape {np.shape(values)}"
        )
    return matrix


def to_coded(natural, factors: Sequence[Factor]) -> np.ndarray:
    """Convert natural values to coded units.

    Parameters
    ----------
    natural : array_like, shape (n_runs, k) or (k,)
        Natural values, column j in the units of ``factors[j]``.
    factors : sequence of Factor, length k

    Returns
    -------
    numpy.ndarray, shape (n_runs, k)
        Coded values ``(X - centre) / half_range``.
    """
    matrix = _as_matrix(natural, factors, "natural values")
    centers = np.array([f.center for f in factors])
    half_ranges = np.array([f.half_range for f in factors])
    return (matrix - centers) / half_ranges


def to_natural(coded, factors: Sequence[Factor]) -> np.ndarray:
    """Convert coded values to natural units (inverse of :func:`to_coded`).

    Parameters
    ----------
    coded : array_like, shape (n_runs, k) or (k,)
    factors : sequence of Factor, length k

    Returns
    -------
    numpy.ndarray, shape (n_runs, k)
        Natural values ``centre + x * half_range``.
    """
    matrix = _as_matrix(coded, factors, "coded values")
    centers = np.array([f.center for f in factors])
    half_ranges = np.array([f.half_range for f in factors])
    return matrix * half_ranges + centers


def factors_from_mapping(levels: Mapping[str, tuple[float, float]]) -> list[Factor]:
    """``{"X1": (0.51, 0.39), ...}`` -> ``[Factor("X1", 0.51, 0.39), ...]`` (order preserved)."""
    return [Factor(name, low, high) for name, (low, high) in levels.items()]
