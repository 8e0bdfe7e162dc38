"""Inverting the response surface for a target response (Zhang et al. 2026, section 2.5.4)."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cotcal.design.coding import Factor
from cotcal.errors import ConfigError, StatsError
from cotcal.stats.invert import invert_rsm, reachable_range
from cotcal.stats.rsm import fit_quadratic
from cotcal.stats.table import read_table

PAPER = Path(__file__).resolve().parents[2] / "data" / "paper"
FACTORS = ["X1", "X2", "X3", "X4"]
COLUMNS = ["X1_restitution", "X2_rolling", "X3_static", "X4_surface_energy", "Y_repose_deg"]
TARGET = 47.46  # measured angle of repose, degrees
PAPER_SOLUTION = {"X1": 0.393, "X2": 0.140, "X3": 0.742, "X4": 1.471}


@pytest.fixture(scope="module")
def fit():
    frame = read_table(PAPER / "table10_bbd.csv", COLUMNS)
    frame = frame.rename(columns=dict(zip(COLUMNS, [*FACTORS, "Y"], strict=True)))
    return fit_quadratic(frame, FACTORS, "Y")


def coded_norm(fit, natural: dict) -> float:
    coded = np.array([float(fit.coding[name].code(natural[name])) for name in FACTORS])
    return float(np.linalg.norm(coded))


def test_paper_solution_predicts_target(fit):
    # Design-Expert's optimum in the paper: 0.393, 0.140, 0.742, 1.471 -> 47.37 deg here.
    assert fit.predict(PAPER_SOLUTION) == pytest.approx(TARGET, abs=0.2)


@pytest.fixture(scope="module")
def solution(fit):
    return invert_rsm(fit, TARGET)


def test_solution_hits_target_inside_box(fit, solution):
    assert solution.predicted == pytest.approx(TARGET, abs=1e-6)
    assert fit.predict(solution.solution) == pytest.approx(TARGET, abs=1e-6)
    assert all(-1 - 1e-9 <= value <= 1 + 1e-9 for value in solution.coded.values())
    for name in FACTORS:
        assert float(fit.coding[name].code(solution.solution[name])) == pytest.approx(
            solution.coded[name]
        )


def test_solution_is_nearest_to_centre(fit, solution):
    x = np.array([solution.coded[name] for name in FACTORS])
    # Nearer the centre than the paper's (desirability-based) solution ...
    assert np.linalg.norm(x) < coded_norm(fit, PAPER_SOLUTION)
    # ... and a Lagrange point of min ||x||^2 s.t. f(x) = target (interior): x parallel to grad f.
    gradient = fit.linear + 2 * fit.quadratic_matrix @ x
    cosine = x @ gradient / (np.linalg.norm(x) * np.linalg.norm(gradient))
    assert abs(cosine) == pytest.approx(1.0, abs=1e-6)
    # ... and no sampled point of the level set inside the box is nearer the centre.
    rng = np.random.default_rng(0)
    samples = rng.uniform(-1, 1, size=(20000, 4))
    close = samples[np.abs(fit.predict_coded(samples) - TARGET) < 0.02]
    assert close.size
    assert np.linalg.norm(close, axis=1).min() >= np.linalg.norm(x) - 0.01


def test_fixed_factor_is_pinned(fit):
    pinned = invert_rsm(fit, TARGET, fixed={"X2": 0.14})
    assert pinned.solution["X2"] == pytest.approx(0.14)
    assert pinned.coded["X2"] == pytest.approx(-1.0)
    assert pinned.predicted == pytest.approx(TARGET, abs=1e-6)


def test_natural_bounds_restrict_the_search(fit):
    bounded = invert_rsm(fit, TARGET, bounds={"X1": (0.39, 0.40)})
    assert 0.39 - 1e-9 <= bounded.solution["X1"] <= 0.40 + 1e-9
    assert bounded.predicted == pytest.approx(TARGET, abs=1e-6)


def test_unreachable_target_reports_range(fit):
    low, high = reachable_range(fit)
    assert low == pytest.approx(29.866, abs=1e-3)
    assert high == pytest.approx(59.190, abs=1e-3)
    with pytest.raises(StatsError, match=r"target 70 .*between 29\.86\d* and 59\.19\d*"):
        invert_rsm(fit, 70.0)


def test_fixed_outside_box_rejected(fit):
    with pytest.raises(ConfigError, match=r"fixed value X1=0.6 lies outside .*\[0.39, 0.51\]"):
        invert_rsm(fit, TARGET, fixed={"X1": 0.6})


def test_unknown_factor_rejected(fit):
    with pytest.raises(ConfigError, match=r"cannot fix X9: not a model factor"):
        invert_rsm(fit, TARGET, fixed={"X9": 1.0})


def test_plane_has_analytic_answer():
    # y = 1 + A + B on a 3x3 grid (natural = coded): nearest point to the centre with y = 2
    # is (0.5, 0.5).
    grid = [(a, b) for a in (-1.0, 0.0, 1.0) for b in (-1.0, 0.0, 1.0)]
    frame = pd.DataFrame(grid, columns=["A", "B"])
    frame["y"] = 1 + frame.A + frame.B
    plane = fit_quadratic(frame, ["A", "B"], "y")
    result = invert_rsm(plane, 2.0)
    assert result.coded == pytest.approx({"A": 0.5, "B": 0.5}, abs=1e-6)
    pinned = invert_rsm(plane, 2.0, fixed={"A": 1.0})
    assert pinned.solution == pytest.approx({"A": 1.0, "B": 0.0}, abs=1e-6)


def test_reversed_coding_gives_same_natural_solution():
    grid = [(a, b) for a in (0.0, 0.5, 1.0) for b in (10.0, 20.0, 30.0)]
    frame = pd.DataFrame(grid, columns=["A", "B"])
    frame["y"] = 2 * frame.A + 0.1 * frame.B + 0.5 * frame.A**2
    ascending = fit_quadratic(frame, ["A", "B"], "y")
    reversed_a = fit_quadratic(frame, ["A", "B"], "y", coding={"A": Factor("A", 1.0, 0.0)})
    one = invert_rsm(ascending, 3.0).solution
    two = invert_rsm(reversed_a, 3.0).solution
    assert one == pytest.approx(two, abs=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_reachable_range_of_a_saddle_is_the_exact_box_extreme(seed):
    # an indefinite quadratic in three factors: its extremes sit on edges or faces of the box,
    # where a multistart search can stop short; a dense grid bounds them from inside
    rng = np.random.default_rng(seed)
    coded = np.array(np.meshgrid(*[[-1.0, 0.0, 1.0]] * 3)).reshape(3, -1).T
    coded = np.vstack([coded, rng.uniform(-1, 1, (20, 3))])
    frame = pd.DataFrame(coded, columns=["a", "b", "c"])
    a, b, c = coded.T
    frame["y"] = 1 + 0.3 * a - 0.2 * b + a**2 - 1.5 * b**2 + 0.8 * a * c - c**2 + rng.normal(0, 1e-3, len(a))
    fit = fit_quadratic(frame, ["a", "b", "c"], "y")
    low, high = reachable_range(fit)
    grid = np.array(np.meshgrid(*[np.linspace(-1, 1, 61)] * 3)).reshape(3, -1).T
    values = np.asarray(fit.predict(pd.DataFrame(grid, columns=["a", "b", "c"])), float)
    step = 2 / 60  # a grid misses the optimum by at most ~|gradient| · step
    assert values.min() - 0.2 * step <= low <= values.min() + 1e-12
    assert values.max() - 1e-12 <= high <= values.max() + 0.2 * step
