"""Calibration curves of Zhang et al. (2026), Eqs. (7), (8), (10), (11), (13), (14).

The printed equations lost their minus signs in text extraction; the signs used here are the
ones the tables imply (and that reproduce the paper's inversions).  Every printed coefficient
is compared to the least-squares fit of its table at the printed precision (half a unit in the
last printed digit).
"""

from pathlib import Path

import numpy as np
import pytest

from cotcal.errors import StatsError
from cotcal.stats.curve import fit_polynomial, invert_curve
from cotcal.stats.table import read_table
from tests.printed import assert_printed

PAPER = Path(__file__).resolve().parents[2] / "data" / "paper"




# (table, x, y, printed (a2, a1, a0), printed R2, measured y, printed x at the measured y)
# fmt: off
CASES = {
    "eq7": ("table3_restitution.csv", "e_pair1", "h1_mm", ("-189.773", "262.281", "-23.669"),
            "0.9956", 26.3, "0.228"),
    "eq8": ("table3_restitution.csv", "e_pair2", "h2_mm", ("317.424", "-95.068", "25.006"),
            "0.999", 32.5, "0.364"),
    "eq10": ("table4_static_friction.csv", "mu_pair1", "theta1_deg",
             ("-345.83", "483.08", "-134.36"), "0.983", 32.81, "0.632"),
    "eq11": ("table4_static_friction.csv", "mu_pair2", "theta2_deg",
             ("-210.98", "163.45", "-12.91"), "0.9933", 15.64, "0.266"),
    "eq13": ("table5_rolling_friction.csv", "mur_pair1", "L1_mm",
             ("-4027.8", "1271.4", "-48.169"), "0.982", 45.48, "0.199"),
}
# fmt: on


def load(table, x, y):
    frame = read_table(PAPER / table, [x, y])
    return frame[x].to_numpy(), frame[y].to_numpy()


@pytest.mark.parametrize("equation", sorted(CASES))
def test_fit_reproduces_printed_equation(equation):
    table, x, y, (a2, a1, a0), r2, _, _ = CASES[equation]
    fit = fit_polynomial(*load(table, x, y), degree=2)
    assert_printed(fit.coefficients[2], a2)
    assert_printed(fit.coefficients[1], a1)
    assert_printed(fit.coefficients[0], a0)
    assert_printed(fit.r2, r2)
    assert fit.n == 10


@pytest.mark.parametrize("equation", sorted(CASES))
def test_inversion_at_measured_value_reproduces_paper(equation):
    table, x, y, _, _, measured, printed_x = CASES[equation]
    inversion = invert_curve(fit_polynomial(*load(table, x, y)), measured)
    assert_printed(inversion.x, printed_x)
    assert len(inversion.roots) == 2
    assert list(inversion.roots) == sorted(inversion.roots)


def test_eq14_table5_pair2_fit_and_inversion():
    # Eq. (14) as printed (signs restored): L2 = -2436.9 mur^2 + 76.028 mur + 114, R2 = 0.995.
    # Table 5 does NOT reproduce it: the least-squares fit of Table 5 (pair 2) is
    #   L2 = -7487.37 mur^2 + 1721.48 mur - 19.349,  R2 = 0.9842
    # i.e. a2 differs by -5050, a1 by +1645, a0 by -133 and R2 by -0.011.  We test against the
    # table's fit.  The inversion at L = 66.75 mm still gives 0.156 as printed (0.15639).
    x, y = load("table5_rolling_friction.csv", "mur_pair2", "L2_mm")
    fit = fit_polynomial(x, y)
    np.testing.assert_allclose(fit.coefficients, [-19.34908, 1721.48232, -7487.37374], rtol=1e-6)
    assert_printed(fit.r2, "0.98424")
    inversion = invert_curve(fit, 66.75)
    assert_printed(inversion.x, "0.156")
    assert not inversion.extrapolated


def test_eq14_is_reproduced_if_table5_group5_reads_61_95():
    # The likely cause of the mismatch above: group 5 (mur = 0.162) of Table 5 prints
    # L2 = 64.95 mm, which also breaks the otherwise monotone decrease (64.33 -> 64.95).  With
    # 61.95 mm the fit gives -2436.87, 76.028, 113.996 and R2 = 0.9954, i.e. printed Eq. (14).
    x, y = load("table5_rolling_friction.csv", "mur_pair2", "L2_mm")
    y = y.copy()
    assert y[4] == 64.95
    y[4] = 61.95
    fit = fit_polynomial(x, y)
    assert_printed(fit.coefficients[2], "-2436.9")
    assert_printed(fit.coefficients[1], "76.028")
    assert_printed(fit.coefficients[0], "114")
    assert_printed(fit.r2, "0.995")


def test_extrapolated_flag_and_root_choice():
    # Table 3 pair 1: h = 26.3 mm is below every simulated height (30.11..43.03 mm), so the
    # chosen root 0.228 lies outside the sampled e range [0.25, 0.34]; the other root (1.154)
    # is farther away.
    x, y = load("table3_restitution.csv", "e_pair1", "h1_mm")
    inversion = invert_curve(fit_polynomial(x, y), 26.3)
    assert inversion.extrapolated
    assert inversion.range == (0.25, 0.34)
    assert inversion.roots[1] == pytest.approx(1.15388, abs=1e-4)
    # Table 4 pair 1: theta = 32.81 deg lies inside the data; the root 0.765 is rejected.
    x, y = load("table4_static_friction.csv", "mu_pair1", "theta1_deg")
    inversion = invert_curve(fit_polynomial(x, y), 32.81)
    assert not inversion.extrapolated
    assert inversion.roots[1] == pytest.approx(0.76490, abs=1e-4)


def test_exact_quadratic_and_predict():
    fit = fit_polynomial([0.0, 1.0, 2.0, 3.0], [1.0, 2.0, 5.0, 10.0])
    np.testing.assert_allclose(fit.coefficients, [1.0, 0.0, 1.0], atol=1e-12)
    assert fit.r2 == pytest.approx(1.0)
    assert fit.predict(4.0) == pytest.approx(17.0)
    np.testing.assert_allclose(fit.predict(np.array([0.0, 2.0])), [1.0, 5.0])


def test_equation_text_restores_signs():
    x, y = load("table3_restitution.csv", "e_pair1", "h1_mm")
    assert fit_polynomial(x, y).equation("e", "h") == "h = -189.8 e^2 + 262.3 e - 23.67"


def test_linear_fit_has_one_root():
    fit = fit_polynomial([1.0, 2.0, 3.0], [2.0, 4.0, 6.0], degree=1)
    inversion = invert_curve(fit, 5.0)
    assert inversion.roots == pytest.approx((2.5,))
    assert inversion.x == pytest.approx(2.5)


def test_two_roots_inside_prefers_the_one_nearer_the_middle():
    x = np.linspace(-1.0, 2.0, 7)  # range [-1, 2], middle 0.5
    inversion = invert_curve(fit_polynomial(x, x**2), 0.81)
    assert inversion.roots == pytest.approx((-0.9, 0.9))
    assert inversion.x == pytest.approx(0.9)
    assert not inversion.extrapolated


def test_unreachable_target_names_the_reachable_range():
    x, y = load("table4_static_friction.csv", "mu_pair1", "theta1_deg")
    fit = fit_polynomial(x, y)  # downward parabola, maximum about 34.3 deg
    with pytest.raises(StatsError, match=r"no real x gives the target 40.*at most 34\.3"):
        invert_curve(fit, 40.0)


def test_target_at_the_vertex_is_a_double_root():
    x = np.array([-1.0, 0.0, 1.0, 2.0])
    inversion = invert_curve(fit_polynomial(x, 3.0 - (x - 0.5) ** 2), 3.0)  # maximum 3 at 0.5
    assert inversion.roots == pytest.approx((0.5, 0.5))
    assert inversion.x == pytest.approx(0.5)


def test_constant_curve_cannot_be_inverted():
    fit = fit_polynomial([1.0, 2.0, 3.0], [5.0, 5.0, 5.0])
    with pytest.raises(StatsError, match="constant"):
        invert_curve(fit, 4.0)


@pytest.mark.parametrize(
    ("x", "y", "degree", "message"),
    [
        ([1.0, 2.0], [1.0, 2.0], 2, r"at least 3 distinct x values, found 2"),
        ([1.0, 1.0, 1.0], [1.0, 2.0, 3.0], 2, r"at least 3 distinct x values, found 1"),
        ([1.0, 2.0, 3.0], [1.0, 2.0], 2, r"same length"),
        ([1.0, np.nan, 3.0, 4.0], [1.0, 2.0, 3.0, 4.0], 2, r"x contains non-finite.*\[1\]"),
        ([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 0, r"degree must be an integer >= 1"),
    ],
)
def test_invalid_input(x, y, degree, message):
    with pytest.raises(StatsError, match=message):
        fit_polynomial(x, y, degree=degree)
