"""Statistics stage: calibration curves, response-surface fits, ANOVA and inversion.

Plotting lives in :mod:`cotcal.stats.plots` (imports matplotlib lazily, not re-exported).
"""

from cotcal.stats.anova import ANOVA_COLUMNS, anova_table, pure_error
from cotcal.stats.curve import CurveFit, CurveInversion, fit_polynomial, invert_curve
from cotcal.stats.invert import Solution, invert_rsm, reachable_range
from cotcal.stats.rsm import RSMFit, Term, fit_quadratic, model_matrix, quadratic_terms

__all__ = [
    "ANOVA_COLUMNS",
    "CurveFit",
    "CurveInversion",
    "RSMFit",
    "Solution",
    "Term",
    "anova_table",
    "fit_polynomial",
    "fit_quadratic",
    "invert_curve",
    "invert_rsm",
    "model_matrix",
    "pure_error",
    "quadratic_terms",
    "reachable_range",
]
