"""The local-regression verification: its fit, the coverage of its interval at the reported point
(measured by simulation), its cost at a biased candidate, its moves and its lack-of-fit guard.

The response along the line is a known function plus Gaussian scatter (allowed here: the
statistics are tested, not the simulator; the loop on real LIGGGHTS is in
tests/integration/test_sequential_smoke.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cotcal.calibrate.line_verification import (
    Line,
    LineVerificationSettings,
    fit_line,
    verify_along_line,
)

TARGET, TOL = 47.46, 0.95
LINE = Line(centre=np.array([0.0, 0.5, 0.5, 0.6]), step=np.array([0.0, 0.0, 0.0, 0.05]),
            s_min=-8.0, s_max=8.0, slope_deg=1.9)


def simulate(bias: float, slope: float, sd: float, seed: int, curvature: float = 0.0):
    """run_levels for θ(s) = T + bias + slope·s + curvature·s², and θ itself."""
    rng = np.random.default_rng(seed)

    def theta(s):
        return TARGET + bias + slope * s + curvature * s**2

    def run_levels(levels):
        return [(s, theta(s) + rng.normal(0, sd, n)) for s, n in levels]

    return run_levels, theta


def settings(sd: float, **kw) -> LineVerificationSettings:
    needed = math.ceil((1.96 * sd / TOL) ** 2)
    return LineVerificationSettings(TARGET, TOL, 0.95, chunk=60, expected_runs=needed, **kw)


def test_the_fit_is_least_squares_with_the_regression_interval():
    from scipy.stats import linregress
    from scipy.stats import t as student

    rng = np.random.default_rng(0)
    s = np.repeat([-1.0, 0.0, 1.0], 20)
    y = 47.0 + 2.0 * s + rng.normal(0, 1.5, s.size)
    fit = fit_line(s, y, TARGET, TOL, 0.95)
    ref = linregress(s, y)
    assert fit.slope == pytest.approx(ref.slope) and fit.intercept == pytest.approx(ref.intercept)
    assert fit.slope_se == pytest.approx(ref.stderr)
    # the crossing of the target, and the interval there: t with the residual dof (N − 2)
    assert fit.crossing == pytest.approx((TARGET - ref.intercept) / ref.slope)
    assert fit.mean == pytest.approx(TARGET) and fit.dof == 58
    resid_sd = math.sqrt(np.sum((y - ref.intercept - ref.slope * s) ** 2) / 58)
    half = student.ppf(0.975, 58) * resid_sd * math.sqrt(1 / 60 + fit.s_star**2 / 40)
    assert fit.ci == pytest.approx((TARGET - half, TARGET + half))
    # no lack of fit on a straight line; the prediction keeps the design's lever
    assert fit.lack_of_fit_p > 0.01 and fit.levels == 3
    assert fit.predicted_runs == pytest.approx((half / TOL) ** 2 * 60)
    assert fit.floor_runs == pytest.approx((student.ppf(0.975, 58) * resid_sd / TOL) ** 2)


def test_the_interval_at_the_reported_point_covers_the_truth_at_its_level():
    """400 verifications from candidates up to ±tol/2 off, stopped at the first look whose interval
    fits: the share whose interval contains the true mean at the reported point is the coverage."""
    covered = confirmed = 0
    reps = 400
    rng = np.random.default_rng(1)
    for rep in range(reps):
        bias = rng.uniform(-TOL / 2, TOL / 2)
        run_levels, theta = simulate(bias, slope=1.9, sd=4.0, seed=rep)
        record = verify_along_line(run_levels, LINE, settings(4.0), budget=2000, guard_sd=4.0,
                                   guard_dof=500)
        lo, hi = record["ci_deg"]
        covered += lo <= theta(record["s_star"]) <= hi
        confirmed += record["outcome"] == "confirmed"
    # nominal 0.95; 3 binomial sd (0.011 each) below it is a failure
    assert covered / reps >= 0.95 - 3 * math.sqrt(0.95 * 0.05 / reps)
    assert confirmed >= 0.9 * reps


def test_a_biased_candidate_costs_about_what_an_on_target_point_does():
    """Half a tolerance off, one point would need (z·σ/(tol − |bias|))² = 4 N* runs; the line needs
    about N* (its lever at s* ≈ 0.25 adds ~10 %)."""
    sd = 6.0
    n_star = (1.96 * sd / TOL) ** 2
    runs = []
    for rep in range(40):
        run_levels, _ = simulate(TOL / 2, slope=1.9, sd=sd, seed=100 + rep)
        record = verify_along_line(run_levels, LINE, settings(sd), budget=2000)
        assert record["outcome"] in ("confirmed", "lack_of_fit")
        runs.append(record["runs"])
    assert np.mean(runs) <= 1.4 * n_star
    assert np.mean(runs) < 0.5 * (1.96 * sd / (TOL - TOL / 2)) ** 2


def test_a_candidate_off_by_steps_moves_along_the_line_and_keeps_its_runs():
    covered = confirmed = 0
    for seed in range(20):
        run_levels, theta = simulate(bias=-5.0, slope=1.9, sd=2.0, seed=seed)  # crossing at s ≈ +2.6
        notes = []
        record = verify_along_line(run_levels, LINE, settings(2.0), budget=2000, note=notes.append)
        assert record["moves"] >= 1 and record["outcome"] in ("confirmed", "lack_of_fit")
        confirmed += record["outcome"] == "confirmed"  # lack of fit: the test's 5 % false alarms
        lo, hi = record["ci_deg"]
        covered += lo <= theta(record["s_star"]) <= hi
        assert {level["s"] for level in record["levels"]} >= {-1.0, 0.0, 1.0}  # the first levels stay
        assert any("moves along the line" in n for n in notes)
        assert "N*" in notes[0] and record["predicted_runs"] > 0
    assert covered >= 17 and confirmed >= 17  # nominal 19 of 20


def test_a_curved_response_is_rejected_for_lack_of_fit():
    run_levels, _ = simulate(bias=0.0, slope=1.9, sd=1.0, seed=3, curvature=1.5)
    record = verify_along_line(run_levels, LINE, settings(1.0), budget=2000)
    assert record["outcome"] == "lack_of_fit" and record["lack_of_fit"]["p"] < 0.05


def test_a_budget_below_the_need_is_futile_with_the_runs_it_would_take():
    run_levels, _ = simulate(bias=0.2, slope=1.9, sd=14.5, seed=4)
    record = verify_along_line(run_levels, LINE, settings(14.5), budget=400)
    assert record["outcome"] == "futile" and record["runs"] <= 400
    assert record["floor_runs_final"] > 600  # ~900 at σ = 14.5°, tol = 0.95°


def test_the_cap_is_never_exceeded():
    run_levels, _ = simulate(bias=0.0, slope=1.9, sd=3.0, seed=5)
    record = verify_along_line(run_levels, LINE, settings(3.0, max_runs=20), budget=2000)
    assert record["runs"] <= 20 and record["outcome"] in ("inconclusive", "confirmed")


def test_a_noisy_line_far_from_its_crossing_confirms_within_about_n_star():
    """Cotton seed 2's line: slope 1.6°/step at sd 16.7° (N* ≈ 1190), the crossing 2.5 steps from the
    candidate, 1664 runs left. A 2-standard-error slope took ~650 runs before the first move, and
    the runs before the moves held s̄ far from s*: 15 of 60 confirmed. Moving on the slope's sign
    and placing the runs after a move where they pull s̄ to the crossing: about N* runs."""
    sd = 16.7
    n_star = (1.96 * sd / TOL) ** 2
    confirmed, runs = 0, []
    for seed in range(20):
        run_levels, theta = simulate(bias=-4.0, slope=1.6, sd=sd, seed=300 + seed)
        record = verify_along_line(run_levels, LINE, settings(11.0), budget=1664, guard_sd=11.0,
                                   guard_dof=300)
        confirmed += record["outcome"] == "confirmed"
        runs.append(record["runs"])
        assert record["moves"] >= 1
    assert confirmed >= 16
    assert np.median(runs) <= 1.2 * n_star


def test_after_a_move_the_runs_pull_the_design_mean_to_the_crossing():
    from cotcal.calibrate.line_verification import _allocate

    before = np.repeat([-1.0, 0.0, 1.0], 100)  # s̄ = 0, the crossing at 2.4
    ask = dict(_allocate([1.0, 2.0, 3.0], 60, before, 2.4, 2))
    assert sum(ask.values()) == 60 and min(ask.values()) >= 2
    assert ask[3.0] > ask[2.0] >= ask[1.0]  # the far level gets most
    equal = dict(_allocate([1.0, 2.0, 3.0], 60, before, None, 2))
    assert set(equal.values()) == {20}
