"""Full second-order response-surface model in coded units (Design-Expert style).

The model for factors A, B, ... (coded x = (X - centre) / half_range, see
:mod:`cotcal.design.coding`) is::

    y = b0 + sum_i b_i x_i + sum_{i<j} b_ij x_i x_j + sum_i b_ii x_i^2

with term names ``"1"``, ``"A"``, ``"A*B"`` and ``"A^2"``.  The fit is ordinary least squares
(:func:`numpy.linalg.lstsq`).  This reproduces Eq. (16) and Table 11 of Zhang et al. (2026).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
import pandas as pd

from cotcal.design.coding import Factor
from cotcal.errors import ConfigError, StatsError

__all__ = ["RSMFit", "Term", "fit_quadratic", "model_matrix", "quadratic_terms"]

# Singular values below this fraction of the largest one count as zero (aliased columns).
_RANK_TOL = 1e-10


@dataclass(frozen=True)
class Term:
    """One model term: ``name`` and the power of each factor (e.g. A*B -> (1, 1, 0))."""

    name: str
    powers: tuple[int, ...]


def quadratic_terms(factors: Sequence[str]) -> list[Term]:
    """Terms of the full quadratic model, in Design-Expert order.

    Parameters
    ----------
    factors : sequence of str, length k

    Returns
    -------
    list of Term, length 1 + 2k + k(k-1)/2
        ``"1"``, the k linear terms, the two-factor interactions ``"A*B"`` (i < j), then the
        squares ``"A^2"``.
    """
    k = len(factors)
    terms = [Term("1", (0,) * k)]
    for i, name in enumerate(factors):
        terms.append(Term(name, tuple(1 if m == i else 0 for m in range(k))))
    for i, j in combinations(range(k), 2):
        powers = tuple(1 if m in (i, j) else 0 for m in range(k))
        terms.append(Term(f"{factors[i]}*{factors[j]}", powers))
    for i, name in enumerate(factors):
        terms.append(Term(f"{name}^2", tuple(2 if m == i else 0 for m in range(k))))
    return terms


def model_matrix(coded: np.ndarray, terms: Sequence[Term]) -> np.ndarray:
    """Model matrix: one column per term, ``prod_j x_j ** powers_j``.

    Parameters
    ----------
    coded : numpy.ndarray, shape (n_runs, k)
        Coded factor settings.
    terms : sequence of Term

    Returns
    -------
    numpy.ndarray, shape (n_runs, len(terms))
    """
    coded = np.atleast_2d(np.asarray(coded, dtype=float))
    columns = [np.prod(coded ** np.asarray(term.powers), axis=1) for term in terms]
    return np.column_stack(columns)


@dataclass(frozen=True, eq=False)
class RSMFit:
    """Result of :func:`fit_quadratic`.

    Attributes
    ----------
    factors : tuple of str
        Factor names (columns of the fitted table), in model order.
    response : str
    coding : dict of str -> Factor
        Level −1/+1 of every factor (coded x = (X − centre)/half_range).
    terms : tuple of Term
    coefficients : dict of str -> float
        Coefficient of every term, in coded units, keyed by term name ("1", "A", "A*B", "A^2").
    coded_design : numpy.ndarray, shape (n, k)
        Coded settings of the fitted runs.
    y : numpy.ndarray, shape (n,)
        Observed responses.
    fitted : numpy.ndarray, shape (n,)
    residual_df : int
        n − p (p = number of terms).
    sigma2 : float
        Residual mean square SS_res / residual_df.
    r2, r2_adj, r2_pred : float
        R², adjusted R² and predicted R² = 1 − PRESS/SS_tot (NaN if a run has leverage 1).
    press : float
        Sum of squared leave-one-out prediction errors e_i / (1 − h_ii).
    std_dev : float
        sqrt(sigma2), in response units.
    mean : float
        Mean observed response.
    cv_percent : float
        100 · std_dev / mean.
    adeq_precision : float
        Design-Expert's "Adeq Precision": (max ŷ − min ŷ over the runs) / sqrt(p·σ²/n).
    """

    factors: tuple[str, ...]
    response: str
    coding: dict[str, Factor]
    terms: tuple[Term, ...]
    coefficients: dict[str, float]
    coded_design: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)
    residual_df: int
    sigma2: float
    ss_residual: float
    ss_total: float
    r2: float
    r2_adj: float
    r2_pred: float
    press: float
    std_dev: float
    mean: float
    cv_percent: float
    adeq_precision: float

    @property
    def n(self) -> int:
        """Number of runs fitted."""
        return int(self.y.size)

    @property
    def p(self) -> int:
        """Number of model terms (including the intercept)."""
        return len(self.terms)

    @property
    def residuals(self) -> np.ndarray:
        return self.y - self.fitted

    @property
    def factor_list(self) -> list[Factor]:
        return [self.coding[name] for name in self.factors]

    @property
    def linear(self) -> np.ndarray:
        """Linear coefficients b_i, shape (k,), coded units."""
        return np.array([self.coefficients[name] for name in self.factors])

    @property
    def quadratic_matrix(self) -> np.ndarray:
        """Symmetric B with ``y = b0 + b·x + xᵀ B x``; shape (k, k), coded units."""
        k = len(self.factors)
        matrix = np.zeros((k, k))
        for i, name in enumerate(self.factors):
            matrix[i, i] = self.coefficients[f"{name}^2"]
        for i, j in combinations(range(k), 2):
            half = 0.5 * self.coefficients[f"{self.factors[i]}*{self.factors[j]}"]
            matrix[i, j] = matrix[j, i] = half
        return matrix

    def predict_coded(self, coded) -> np.ndarray:
        """Predicted response at coded settings ``coded``, shape (m, k) or (k,) -> (m,)."""
        coded = np.atleast_2d(np.asarray(coded, dtype=float))
        if coded.shape[1] != len(self.factors):
            raise ConfigError(
                f"coded settings need {len(self.factors)} columns ({', '.join(self.factors)}), "
                f"found shape {coded.shape}"
            )
        beta = np.array([self.coefficients[t.name] for t in self.terms])
        return model_matrix(coded, self.terms) @ beta

    def predict(self, natural: pd.DataFrame | Mapping[str, float]):
        """Predicted response at natural settings.

        Parameters
        ----------
        natural : pandas.DataFrame or mapping of str -> float or array
            One column/key per factor, natural units; extra columns are ignored.

        Returns
        -------
        float or numpy.ndarray, shape (m,)
            A float when every value of a mapping is a scalar.
        """
        missing = [name for name in self.factors if name not in natural]
        if missing:
            raise ConfigError(
                f"prediction input lacks factor(s) {', '.join(missing)}; "
                f"the model needs {', '.join(self.factors)}"
            )
        columns = [np.atleast_1d(np.asarray(natural[name], dtype=float)) for name in self.factors]
        scalar = not isinstance(natural, pd.DataFrame) and all(
            np.ndim(natural[name]) == 0 for name in self.factors
        )
        coded = np.column_stack(
            [self.coding[name].code(col) for name, col in zip(self.factors, columns, strict=True)]
        )
        values = self.predict_coded(coded)
        return float(values[0]) if scalar else values


def _resolve_coding(
    frame: pd.DataFrame,
    factors: Sequence[str],
    coding: Mapping[str, Factor | tuple[float, float]] | None,
) -> dict[str, Factor]:
    coding = dict(coding or {})
    unknown = [name for name in coding if name not in factors]
    if unknown:
        raise ConfigError(
            f"levels given for {', '.join(unknown)}, which is not a model factor; "
            f"factors: {', '.join(factors)}"
        )
    resolved: dict[str, Factor] = {}
    for name in factors:
        given = coding.get(name)
        if given is None:
            resolved[name] = Factor.from_values(name, frame[name].to_numpy(dtype=float))
        elif isinstance(given, Factor):
            resolved[name] = given if given.name == name else Factor(name, given.low, given.high)
        else:
            low, high = given
            resolved[name] = Factor(name, low, high)
    return resolved


def _check_inputs(frame: pd.DataFrame, factors: Sequence[str], response: str) -> None:
    if not isinstance(frame, pd.DataFrame):
        raise ConfigError(f"fit_quadratic needs a pandas DataFrame, found {type(frame).__name__}")
    factors = list(factors)
    if not factors:
        raise ConfigError("fit_quadratic needs at least one factor")
    duplicated = sorted({name for name in factors if factors.count(name) > 1})
    if duplicated:
        raise ConfigError(f"factor(s) listed twice: {', '.join(duplicated)}")
    bad_names = [name for name in factors if "*" in name or "^" in name or name == "1"]
    if bad_names:
        raise ConfigError(
            f"factor name(s) {', '.join(repr(n) for n in bad_names)} clash with term names "
            "('1', 'A*B', 'A^2'); rename the column(s)"
        )
    if response in factors:
        raise ConfigError(f"response {response!r} is also listed as a factor")
    missing = [c for c in [*factors, response] if c not in frame.columns]
    if missing:
        raise ConfigError(
            f"column(s) {', '.join(repr(c) for c in missing)} not in the table; "
            f"available columns: {', '.join(map(str, frame.columns))}"
        )
    for column in [*factors, response]:
        values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise StatsError(
                f"column {column!r} has missing/non-numeric values in row(s) "
                f"{(bad + 1).tolist()} (1-based); remove failed runs before fitting"
            )


def _aliased_terms(matrix: np.ndarray, terms: Sequence[Term]) -> list[str]:
    """Describe which terms are linear combinations of earlier ones."""
    scale = np.linalg.norm(matrix, axis=0)
    scale[scale == 0] = 1.0
    scaled = matrix / scale
    kept: list[int] = []
    messages = []
    for index, term in enumerate(terms):
        candidate = scaled[:, [*kept, index]]
        singular = np.linalg.svd(candidate, compute_uv=False)
        if singular[-1] > _RANK_TOL * max(singular[0], 1.0) and np.linalg.norm(scaled[:, index]):
            kept.append(index)
            continue
        if not kept or not np.linalg.norm(matrix[:, index]):
            messages.append(f"{term.name} (constant zero in this design)")
            continue
        weights, *_ = np.linalg.lstsq(scaled[:, kept], scaled[:, index], rcond=None)
        partners = [terms[kept[m]].name for m in np.flatnonzero(np.abs(weights) > 1e-8)]
        messages.append(f"{term.name} (aliased with {', '.join(partners)})")
    return messages


def fit_quadratic(
    df: pd.DataFrame,
    factors: Sequence[str],
    response: str,
    coding: Mapping[str, Factor | tuple[float, float]] | None = None,
) -> RSMFit:
    """Least-squares full quadratic response surface in coded units.

    Parameters
    ----------
    df : pandas.DataFrame
        One row per run; natural factor values and the response.
    factors : sequence of str, length k
        Factor columns, in model order.
    response : str
        Response column.
    coding : mapping of str -> Factor or (low, high), optional
        Natural values of levels −1 and +1 per factor (``low`` may exceed ``high`` for a
        reversed factor, as X1 in Table 9 of the paper).  Factors left out are coded from the
        data: minimum -> −1, maximum -> +1.

    Returns
    -------
    RSMFit

    Raises
    ------
    ConfigError
        Missing columns, duplicated or clashing factor names, bad levels.
    StatsError
        NaN/non-numeric data, too few runs (n <= p), or a singular design (the message names
        the aliased terms).

    Examples
    --------
    >>> from cotcal.design.doe import box_behnken
    >>> x = box_behnken(3, n_center=3)
    >>> df = pd.DataFrame(x, columns=["A", "B", "C"])
    >>> df["y"] = 1 + 2 * df.A - df.B * df.C + 0.5 * df.C**2
    >>> fit = fit_quadratic(df, ["A", "B", "C"], "y")
    >>> round(fit.coefficients["A"], 6), round(fit.coefficients["B*C"], 6)
    (2.0, -1.0)
    """
    _check_inputs(df, factors, response)
    factors = tuple(factors)
    resolved = _resolve_coding(df, factors, coding)
    natural = df[list(factors)].to_numpy(dtype=float)
    coded = np.column_stack([resolved[name].code(natural[:, j]) for j, name in enumerate(factors)])
    y = df[response].to_numpy(dtype=float)
    terms = quadratic_terms(factors)
    n, p = y.size, len(terms)
    if n <= p:
        raise StatsError(
            f"a full quadratic in {len(factors)} factors has {p} terms and needs at least "
            f"{p + 1} runs to leave residual degrees of freedom, found {n} runs; add runs "
            "(e.g. centre points) or use fewer factors"
        )
    matrix = model_matrix(coded, terms)
    singular = np.linalg.svd(
        matrix / np.maximum(np.linalg.norm(matrix, axis=0), 1e-300), compute_uv=False
    )
    if singular[-1] <= _RANK_TOL * singular[0]:
        aliased = _aliased_terms(matrix, terms)
        raise StatsError(
            f"singular design for response {response!r}: the runs cannot separate every term of "
            f"the quadratic model: {'; '.join(aliased)}; use a design with at least three "
            "levels per factor and enough distinct runs (e.g. Box-Behnken)"
        )
    beta, *_ = np.linalg.lstsq(matrix, y, rcond=None)
    fitted = matrix @ beta
    residuals = y - fitted
    residual_df = n - p
    ss_residual = float(residuals @ residuals)
    mean = float(y.mean())
    ss_total = float(np.sum((y - mean) ** 2))
    sigma2 = ss_residual / residual_df
    q, _ = np.linalg.qr(matrix)
    leverage = np.sum(q**2, axis=1)
    if np.any(leverage >= 1.0 - 1e-10):
        press = float("inf")
    else:
        press = float(np.sum((residuals / (1.0 - leverage)) ** 2))
    if ss_total > 0:
        r2 = 1.0 - ss_residual / ss_total
        r2_adj = 1.0 - (ss_residual / residual_df) / (ss_total / (n - 1))
        r2_pred = 1.0 - press / ss_total if np.isfinite(press) else float("nan")
    else:
        r2 = r2_adj = r2_pred = float("nan")
    std_dev = float(np.sqrt(sigma2))
    cv_percent = 100.0 * std_dev / mean if mean != 0 else float("nan")
    mean_prediction_variance = p * sigma2 / n
    spread = float(fitted.max() - fitted.min())
    adeq_precision = (
        spread / np.sqrt(mean_prediction_variance) if mean_prediction_variance > 0 else float("inf")
    )
    return RSMFit(
        factors=factors,
        response=response,
        coding=resolved,
        terms=tuple(terms),
        coefficients={t.name: float(b) for t, b in zip(terms, beta, strict=True)},
        coded_design=coded,
        y=y,
        fitted=fitted,
        residual_df=residual_df,
        sigma2=float(sigma2),
        ss_residual=ss_residual,
        ss_total=ss_total,
        r2=float(r2),
        r2_adj=float(r2_adj),
        r2_pred=float(r2_pred),
        press=press,
        std_dev=std_dev,
        mean=mean,
        cv_percent=float(cv_percent),
        adeq_precision=float(adeq_precision),
    )
