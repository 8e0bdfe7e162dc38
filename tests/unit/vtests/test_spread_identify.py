"""The protocol's identification: line, inverse and Fieller's interval on arrays."""

import math

import numpy as np
import pytest
from scipy import stats

from cotcal.vtests.spread_identify import inverse_line


def test_exact_line_inverts_exactly():
    x = np.repeat([0.10, 0.13, 0.16], 4)
    noise = np.tile([0.3, -0.3, 0.1, -0.1], 3)
    fit = inverse_line(x, 120 - 200 * x + noise, 92.87)
    assert fit["ok"] and fit["slope_resolved"]
    assert fit["value"] == pytest.approx((120 - 92.87) / 200, abs=2e-3)
    lo, hi = fit["ci95"]
    assert lo < fit["value"] < hi


def test_fieller_interval_is_where_the_band_holds_the_target():
    rng = np.random.default_rng(4)
    x = np.repeat([0.10, 0.13, 0.16], 4)
    y = 120 - 200 * x + rng.normal(0, 4.0, x.size)
    fit = inverse_line(x, y, 95.0)
    res = stats.linregress(x, y)
    n, xm = len(x), x.mean()
    s = fit["residual_sd"]
    sxx = ((x - xm) ** 2).sum()
    t = stats.t.ppf(0.975, n - 2)

    def inside(v):
        half = t * s * math.sqrt(1 / n + (v - xm) ** 2 / sxx)
        return abs(res.intercept + res.slope * v - 95.0) <= half

    lo, hi = fit["ci95"]
    grid = np.linspace(lo - 0.05, hi + 0.05, 2001)
    held = grid[[inside(v) for v in grid]]
    assert held.min() == pytest.approx(lo, abs=1e-4) and held.max() == pytest.approx(hi, abs=1e-4)


def test_unresolved_slope_is_not_identified():
    x = np.repeat([0.10, 0.13, 0.16], 3)
    y = np.array([95, 90, 99, 93, 97, 91, 96, 92, 94.0])
    fit = inverse_line(x, y, 92.87)
    assert not fit["ok"] and "not resolved" in fit["reason"]
    assert fit["ci95"] == [-math.inf, math.inf]


def test_too_few_runs():
    assert not inverse_line([0.1, 0.1], [90, 91], 92)["ok"]
