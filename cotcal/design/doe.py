"""Experimental designs: Box–Behnken (coded units), steepest-ascent paths, single-factor series.

Box–Behnken designs follow Box & Behnken (1960), "Some new three level designs for the study
of quantitative variables", Technometrics 2(4):455–475:

* k = 3, 4, 5: a 2² factorial (±1) on every pair of factors, the others at 0
  (12, 24 and 40 edge runs), pairs in Box–Behnken's (and Design-Expert's) order;
* k = 6, 7: a 2³ factorial on each block of three factors of a (partially) balanced
  incomplete block design (6 and 7 blocks: 48 and 56 edge runs) — not all pairs.

Within each block the first factor varies fastest, as in pyDOE3's ``bbdesign``.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from cotcal.design.coding import Factor, to_natural
from cotcal.errors import ConfigError

__all__ = [
    "BOX_BEHNKEN_BLOCKS",
    "box_behnken",
    "design_table",
    "single_factor",
    "steepest_ascent",
]

# Factor blocks (1-based, as tabulated by Box & Behnken 1960) varied together at ±1.
BOX_BEHNKEN_BLOCKS: dict[int, tuple[tuple[int, ...], ...]] = {
    3: ((1, 2), (1, 3), (2, 3)),
    4: ((1, 2), (3, 4), (1, 4), (2, 3), (1, 3), (2, 4)),
    5: ((1, 2), (3, 4), (2, 5), (1, 3), (4, 5), (2, 3), (1, 4), (3, 5), (1, 5), (2, 4)),
    6: ((1, 2, 4), (2, 3, 5), (3, 4, 6), (1, 4, 5), (2, 5, 6), (1, 3, 6)),
    7: ((4, 5, 6), (1, 6, 7), (2, 5, 7), (1, 2, 4), (3, 4, 7), (1, 3, 5), (2, 3, 6)),
}

# Values rounded to this many decimals (removes 0.39000000000000007-style float noise).
_DECIMALS = 12


def _two_level_factorial(m: int) -> np.ndarray:
    """Full 2^m factorial in ±1, first column varying fastest; shape (2**m, m)."""
    rows = itertools.product((-1.0, 1.0), repeat=m)
    return np.array([row[::-1] for row in rows])


def box_behnken(k: int, n_center: int = 3) -> np.ndarray:
    """Box–Behnken design in coded units.

    Parameters
    ----------
    k : int
        Number of factors, 3 to 7.
    n_center : int, default 3
        Centre points appended at the end (Design-Expert's default for k = 4 is 5, as in
        Table 10 of Zhang et al. 2026).

    Returns
    -------
    numpy.ndarray, shape (n_edge + n_center, k)
        Levels −1, 0, +1.  ``n_edge`` = 12, 24, 40, 48, 56 for k = 3 … 7.

    Raises
    ------
    ConfigError
        k outside 3..7 or negative ``n_center``.

    Examples
    --------
    >>> box_behnken(3, n_center=1)[:5]
    array([[-1., -1.,  0.],
           [ 1., -1.,  0.],
           [-1.,  1.,  0.],
           [ 1.,  1.,  0.],
           [-1.,  0., -1.]])
    """
    if not isinstance(k, int | np.integer) or int(k) not in BOX_BEHNKEN_BLOCKS:
        raise ConfigError(
            f"Box-Behnken designs are tabulated for 3 to 7 factors, found k={k!r}; "
            "give between 3 and 7 --factor options"
        )
    if not isinstance(n_center, int | np.integer) or n_center < 0:
        raise ConfigError(f"number of centre points must be an integer >= 0, found {n_center!r}")
    blocks = []
    for block in BOX_BEHNKEN_BLOCKS[int(k)]:
        factorial = _two_level_factorial(len(block))
        rows = np.zeros((factorial.shape[0], int(k)))
        rows[:, [j - 1 for j in block]] = factorial
        blocks.append(rows)
    blocks.append(np.zeros((int(n_center), int(k))))
    return np.vstack(blocks)


def design_table(coded: np.ndarray, factors: Sequence[Factor]) -> pd.DataFrame:
    """Natural and coded columns of a design, one row per run.

    Parameters
    ----------
    coded : numpy.ndarray, shape (n_runs, k)
    factors : sequence of Factor, length k

    Returns
    -------
    pandas.DataFrame
        Columns ``run`` (1-based), the k natural columns (factor names), then the k coded
        columns named ``<name>_coded``.
    """
    natural = np.round(to_natural(coded, factors), _DECIMALS)
    table = pd.DataFrame({"run": np.arange(1, natural.shape[0] + 1)})
    for j, factor in enumerate(factors):
        table[factor.name] = natural[:, j]
    for j, factor in enumerate(factors):
        table[f"{factor.name}_coded"] = np.asarray(coded, dtype=float)[:, j] + 0.0
    return table


def _check_numbers(values: Mapping[str, float], what: str) -> dict[str, float]:
    if not values:
        raise ConfigError(f"{what} is empty; give NAME=VALUE pairs, e.g. X1=0.75,X2=0.10")
    checked = {}
    for name, value in values.items():
        try:
            number = float(value)
        except (TypeError, ValueError) as err:
            raise ConfigError(f"{what}: {name}={value!r} is not a number") from err
        if not np.isfinite(number):
            raise ConfigError(f"{what}: {name}={value!r} is not a finite number")
        checked[name] = number
    return checked


def steepest_ascent(
    start: Mapping[str, float], step: Mapping[str, float], steps: int
) -> pd.DataFrame:
    """Path of steepest ascent (or descent) in natural units.

    Parameters
    ----------
    start : mapping of str -> float
        Natural value of every factor at the first run.
    step : mapping of str -> float
        Increment per step for every factor of ``start`` (natural units; negative to decrease,
        0 to keep a factor constant).
    steps : int
        Number of steps taken from ``start``; the path has ``steps + 1`` runs.

    Returns
    -------
    pandas.DataFrame, shape (steps + 1, 1 + k)
        Column ``run`` (1-based) and one column per factor: ``start + i * step``.

    Examples
    --------
    Table 8 of Zhang et al. (2026): 11 runs from (0.75, 0.10, 0.44, 0.5):

    >>> path = steepest_ascent({"X1": 0.75, "X4": 0.5}, {"X1": -0.06, "X4": 0.2}, steps=10)
    >>> path.iloc[5].tolist()
    [6.0, 0.45, 1.5]
    """
    start = _check_numbers(start, "start")
    step = _check_numbers(step, "step")
    missing = [name for name in start if name not in step]
    extra = [name for name in step if name not in start]
    if missing or extra:
        raise ConfigError(
            "start and step must name the same factors: "
            + (f"no step for {', '.join(missing)}" if missing else "")
            + ("; " if missing and extra else "")
            + (f"step given for {', '.join(extra)}, which has no start value" if extra else "")
            + " (use 0 to keep a factor constant)"
        )
    if not isinstance(steps, int | np.integer) or steps < 1:
        raise ConfigError(f"steps must be an integer >= 1, found {steps!r}")
    index = np.arange(int(steps) + 1)
    table = pd.DataFrame({"run": index + 1})
    for name, value in start.items():
        table[name] = np.round(value + index * step[name], _DECIMALS)
    return table


def single_factor(base: Mapping[str, float], factor: str, values: Sequence[float]) -> pd.DataFrame:
    """One-factor-at-a-time series: ``base`` with ``factor`` set to each of ``values``.

    Parameters
    ----------
    base : mapping of str -> float
        Natural values of the factors held constant (may be empty).
    factor : str
        The factor varied (need not be in ``base``).
    values : sequence of float
        Its natural values, in run order.

    Returns
    -------
    pandas.DataFrame, shape (len(values), ...)
        Column ``run`` (1-based), the ``base`` factors in their order, then ``factor`` if it
        is not a ``base`` key.

    Examples
    --------
    Runs 1–3 of Table 6 of Zhang et al. (2026):

    >>> single_factor({"X1": 0.15, "X4": 0.0}, "X4", [0.0, 0.5, 1.0])["X4"].tolist()
    [0.0, 0.5, 1.0]
    """
    base = _check_numbers(base, "base") if base else {}
    if not isinstance(factor, str) or not factor:
        raise ConfigError(f"factor must be a factor name, found {factor!r}")
    if len(values) == 0:
        raise ConfigError(f"values for {factor!r} are empty; give e.g. --values 0,0.5,1")
    labelled = {f"{factor} value {i + 1}": value for i, value in enumerate(values)}
    numbers = list(_check_numbers(labelled, "values").values())
    table = pd.DataFrame({"run": np.arange(1, len(numbers) + 1)})
    for name, value in base.items():
        table[name] = value
    table[factor] = numbers
    return table
