"""Verification statistics shared by the strategies: relative error, the t confidence interval of a
mean and the replicates a stated precision needs (the sequential strategy's own verification is
:mod:`cotcal.calibrate.line_verification`).
"""

from __future__ import annotations

import math

import numpy as np


def relative_error_pct(value: float, target: float) -> float:
    return abs(value - target) / target * 100.0


def verify_precision_pct(test) -> float:
    """Half-width (% of the target) the verification's confidence interval is sized for: by
    default half the tolerance, so that a correct solution is not failed by the verification's
    own scatter (a mean of n runs with a ±tolerance interval lands outside ±tolerance 5 % of the
    time even at the exact solution; with ±tolerance/2, almost never)."""
    return test.verify_precision_pct or test.tolerance_pct / 2


def replicates_needed(sd: float, half_width: float, confidence: float) -> int | None:
    """Smallest n with t_{(1+c)/2, n−1} · sd / sqrt(n) <= half_width (None if sd is undefined;
    1 for a scatter-free response): :func:`cotcal.stats.effects.replicates_needed`."""
    from cotcal.stats.effects import replicates_needed as needed

    if math.isfinite(sd) and sd == 0:
        return 1
    return needed(sd, half_width, confidence)


def confidence_interval(values: np.ndarray, confidence: float) -> tuple[float, float]:
    """Two-sided Student-t interval of the mean (NaN below two values): :func:`cotcal.stats.effects.t_interval`."""
    from cotcal.stats.effects import t_interval

    lo, hi = t_interval(np.asarray(values, float).tolist(), confidence)
    return (float(lo), float(hi))
