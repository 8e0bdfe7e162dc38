"""Analysis of variance of a response-surface fit, laid out like Design-Expert's ANOVA table."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats as scipy_stats

from cotcal.stats.rsm import RSMFit, model_matrix

__all__ = ["ANOVA_COLUMNS", "anova_table", "pure_error"]

ANOVA_COLUMNS = ("source", "ss", "df", "ms", "f", "p")

# Coded settings equal to this many decimals count as replicates of the same point.
_REPLICATE_DECIMALS = 9


def pure_error(fit: RSMFit) -> tuple[float, int]:
    """Pure-error sum of squares and degrees of freedom from replicated runs.

    Runs are replicates when their coded factor settings are identical (to 1e-9).

    Returns
    -------
    (ss, df) : (float, int)
        ``ss = sum over groups of sum (y - group mean)^2``, ``df = n - number of groups``;
        ``(0.0, 0)`` without replicates.
    """
    keys = [tuple(row) for row in np.round(fit.coded_design, _REPLICATE_DECIMALS)]
    frame = pd.DataFrame({"key": keys, "y": fit.y})
    grouped = frame.groupby("key", sort=False)["y"]
    deviations = frame["y"] - grouped.transform("mean")
    ss = float(np.sum(deviations.to_numpy() ** 2))
    df = int(len(frame) - grouped.ngroups)
    return ss, df


def _f_test(ms: float, ms_error: float, df: int, df_error: int) -> tuple[float, float]:
    if df <= 0 or df_error <= 0 or not ms_error > 0:
        return float("nan"), float("nan")
    f_value = ms / ms_error
    return float(f_value), float(scipy_stats.f.sf(f_value, df, df_error))


def anova_table(fit: RSMFit) -> pd.DataFrame:
    """ANOVA table of a quadratic response-surface fit.

    Term rows use partial (type III) sums of squares, Design-Expert's default: the increase
    of the residual SS when that term alone is dropped from the full model.  For a
    Box–Behnken design in coded units they coincide with type II sums of squares (the linear
    and interaction columns are orthogonal to each other and to the squares); this is
    checked against statsmodels' ``anova_lm(typ=2)`` and ``anova_lm(typ=3)`` in the tests.

    Parameters
    ----------
    fit : RSMFit

    Returns
    -------
    pandas.DataFrame
        Columns ``source, ss, df, ms, f, p``:

        - ``source``: ``"Model"``, each term name (``"A"``, ``"A*B"``, ``"A^2"``),
          ``"Residual"``, ``"Lack of Fit"`` and ``"Pure Error"`` (only when replicated runs
          exist), ``"Cor Total"``;
        - ``ss``: sum of squares (response units squared); ``df``: degrees of freedom (int);
        - ``ms = ss / df``; ``f``: F value against the residual mean square (lack of fit:
          against the pure-error mean square); ``p``: upper-tail probability of ``f``.

        ``ms``, ``f`` and ``p`` are NaN where they are not defined (e.g. for "Cor Total").
    """
    nan = float("nan")
    terms = list(fit.terms)
    matrix = model_matrix(fit.coded_design, terms)
    ms_residual = fit.sigma2
    df_residual = fit.residual_df
    rows = []
    df_model = len(terms) - 1
    ss_model = fit.ss_total - fit.ss_residual
    f_value, p_value = _f_test(ss_model / df_model, ms_residual, df_model, df_residual)
    rows.append(("Model", ss_model, df_model, ss_model / df_model, f_value, p_value))
    for index, term in enumerate(terms):
        if term.name == "1":
            continue
        reduced = np.delete(matrix, index, axis=1)
        beta, *_ = np.linalg.lstsq(reduced, fit.y, rcond=None)
        ss_reduced = float(np.sum((fit.y - reduced @ beta) ** 2))
        ss_term = max(ss_reduced - fit.ss_residual, 0.0)
        f_value, p_value = _f_test(ss_term, ms_residual, 1, df_residual)
        rows.append((term.name, ss_term, 1, ss_term, f_value, p_value))
    rows.append(("Residual", fit.ss_residual, df_residual, ms_residual, nan, nan))
    ss_pure, df_pure = pure_error(fit)
    if df_pure > 0:
        df_lack = df_residual - df_pure
        ss_lack = max(fit.ss_residual - ss_pure, 0.0)
        ms_pure = ss_pure / df_pure
        if df_lack > 0:
            ms_lack = ss_lack / df_lack
            f_value, p_value = _f_test(ms_lack, ms_pure, df_lack, df_pure)
            rows.append(("Lack of Fit", ss_lack, df_lack, ms_lack, f_value, p_value))
        rows.append(("Pure Error", ss_pure, df_pure, ms_pure, nan, nan))
    rows.append(("Cor Total", fit.ss_total, fit.n - 1, nan, nan, nan))
    table = pd.DataFrame(rows, columns=list(ANOVA_COLUMNS))
    table["df"] = table["df"].astype(int)
    return table
