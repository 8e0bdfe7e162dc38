"""Quadratic response surface on the Box-Behnken data of Zhang et al. (2026), Table 10.

Eq. (16) lost its minus signs in text extraction; with the minus signs restored it reads

    y = 53.05 - 3.46 X1 + 1.77 X2 + 0.6350 X3 + 7.14 X4 - 0.1150 X1X2 - 0.5325 X1X3
        + 0.8850 X1X4 - 0.02 X2X3 - 0.9950 X2X4 + 1.12 X3X4 - 3.12 X1^2 - 0.197 X2^2
        - 2.11 X3^2 - 2.26 X4^2

The signs of the X1, X1X2, X1X3, X1X4 coefficients show that Eq. (16) codes X1 in the usual
ascending way (0.39 -> -1, 0.51 -> +1), NOT as Table 9 lists the levels (0.51 at -1); and the
text agrees ("Y declines as X1 increases", i.e. a negative X1 coefficient in ascending coding).
With Table 9's reversed coding those four coefficients change sign; everything else
(ANOVA, fit statistics, predictions) is identical -- both are tested below.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cotcal.design.coding import Factor
from cotcal.errors import ConfigError, StatsError
from cotcal.stats.anova import anova_table
from cotcal.stats.rsm import fit_quadratic, quadratic_terms
from cotcal.stats.table import read_table
from tests.printed import assert_printed

PAPER = Path(__file__).resolve().parents[2] / "data" / "paper"
FACTORS = ["X1", "X2", "X3", "X4"]
TABLE9_CODING = {  # level -1, level +1 as printed in Table 9
    "X1": (0.51, 0.39),
    "X2": (0.14, 0.16),
    "X3": (0.74, 0.89),
    "X4": (1.3, 1.7),
}




@pytest.fixture(scope="module")
def table10() -> pd.DataFrame:
    columns = ["X1_restitution", "X2_rolling", "X3_static", "X4_surface_energy", "Y_repose_deg"]
    frame = read_table(PAPER / "table10_bbd.csv", columns)
    return frame.rename(columns=dict(zip(columns, [*FACTORS, "Y"], strict=True)))


@pytest.fixture(scope="module")
def fit(table10):
    return fit_quadratic(table10, FACTORS, "Y")


# Eq. (16), signs restored (see module docstring).  X4^2 is handled separately.
EQ16 = {
    "1": "53.05", "X1": "-3.46", "X2": "1.77", "X3": "0.6350", "X4": "7.14",
    "X1*X2": "-0.1150", "X1*X3": "-0.5325", "X1*X4": "0.8850", "X2*X3": "-0.02",
    "X2*X4": "-0.9950", "X3*X4": "1.12", "X1^2": "-3.12", "X2^2": "-0.197", "X3^2": "-2.11",
}  # fmt: skip


def test_term_names():
    names = [t.name for t in quadratic_terms(["A", "B", "C"])]
    assert names == ["1", "A", "B", "C", "A*B", "A*C", "B*C", "A^2", "B^2", "C^2"]


@pytest.mark.parametrize("term", sorted(EQ16))
def test_eq16_coefficients(fit, term):
    assert_printed(fit.coefficients[term], EQ16[term])


def test_eq16_x4_squared_disagrees_with_table10(fit):
    # Printed Eq. (16): -2.26 X4^2.  Table 10 gives -2.6232 (difference -0.363; looks like
    # transposed digits).  Table 11 sides with the table: its X4^2 SS (44.64) follows from
    # b = -2.6232 (SS = b^2 / [(X'X)^-1]_jj); b = -2.26 would give SS = 33.1.
    assert_printed(fit.coefficients["X4^2"], "-2.6232")  # a tie: -2.62325
    table = anova_table(fit).set_index("source")
    assert table.loc["X4^2", "ss"] == pytest.approx(44.64, abs=0.005)
    ss_if_printed = table.loc["X4^2", "ss"] * (2.26 / 2.6232) ** 2
    assert ss_if_printed == pytest.approx(33.1, abs=0.05)


def test_fit_statistics_match_table11_footer(fit):
    # Table 11 footer: R2 = 0.9481; R2adj = 0.8961; CV = 3.81 %.
    assert_printed(fit.r2, "0.9481")
    assert_printed(fit.r2_adj, "0.8961")
    assert_printed(fit.cv_percent, "3.81")
    assert fit.residual_df == 14
    assert fit.n == 29 and fit.p == 15
    assert_printed(fit.sigma2, "3.59")


def test_fit_statistics_against_statsmodels(fit, table10):
    # Not printed in the paper (Std. Dev., Mean, Pred R2, Adeq Precision); computed once with
    # statsmodels 0.15 on the same data in coded units:
    #   m = smf.ols("Y ~ (X1+X2+X3+X4)**2 + I(X1**2)+I(X2**2)+I(X3**2)+I(X4**2)", coded).fit()
    #   h = m.get_influence().hat_matrix_diag; press = ((m.resid / (1 - h))**2).sum()
    #   -> press 270.775422, 1 - press/m.centered_tss 0.720210, sqrt(m.mse_resid) 1.894971,
    #      mean 49.721724, (max(fitted) - min(fitted)) / sqrt(15 * m.mse_resid / 29) 16.379539
    smf = pytest.importorskip("statsmodels.formula.api")
    coded = table10.copy()
    for name, (low, high) in TABLE9_CODING.items():
        coded[name] = Factor(name, min(low, high), max(low, high)).code(table10[name])
    model = smf.ols("Y ~ (X1+X2+X3+X4)**2 + I(X1**2)+I(X2**2)+I(X3**2)+I(X4**2)", coded).fit()
    leverage = model.get_influence().hat_matrix_diag
    press = float(((model.resid / (1 - leverage)) ** 2).sum())
    assert fit.press == pytest.approx(press, rel=1e-9)
    assert fit.press == pytest.approx(270.775422, rel=1e-8)
    assert fit.r2_pred == pytest.approx(0.7202100, abs=1e-7)
    assert fit.std_dev == pytest.approx(1.894971, abs=1e-6)
    assert fit.mean == pytest.approx(49.721724, abs=1e-6)
    assert fit.adeq_precision == pytest.approx(16.379539, abs=1e-6)
    assert fit.r2 == pytest.approx(model.rsquared, rel=1e-12)
    assert fit.r2_adj == pytest.approx(model.rsquared_adj, rel=1e-12)
    assert fit.sigma2 == pytest.approx(model.mse_resid, rel=1e-12)
    np.testing.assert_allclose(fit.fitted, model.fittedvalues, rtol=1e-12)


def test_default_coding_is_ascending_from_data(fit):
    assert fit.coding["X1"] == Factor("X1", 0.39, 0.51)
    assert fit.coding["X3"].center == pytest.approx(0.815)


def test_table9_reversed_coding_flips_only_odd_x1_terms(fit, table10):
    reversed_fit = fit_quadratic(table10, FACTORS, "Y", coding=TABLE9_CODING)
    assert reversed_fit.coding["X1"].reversed
    for term, value in fit.coefficients.items():
        odd_in_x1 = term in ("X1", "X1*X2", "X1*X3", "X1*X4")
        expected = -value if odd_in_x1 else value
        assert reversed_fit.coefficients[term] == pytest.approx(expected, abs=1e-10), term
    np.testing.assert_allclose(reversed_fit.fitted, fit.fitted, rtol=1e-12)
    pd.testing.assert_frame_equal(anova_table(reversed_fit), anova_table(fit), rtol=1e-9)
    assert reversed_fit.r2 == pytest.approx(fit.r2)


def test_coding_accepts_factor_objects(table10):
    coding = {"X1": Factor("X1", 0.51, 0.39)}
    fitted = fit_quadratic(table10, FACTORS, "Y", coding=coding)
    assert fitted.coefficients["X1"] == pytest.approx(3.4625, abs=1e-4)


def test_predict_natural_dict_and_dataframe(fit, table10):
    centre = {"X1": 0.45, "X2": 0.15, "X3": 0.815, "X4": 1.5}
    assert fit.predict(centre) == pytest.approx(fit.coefficients["1"])
    np.testing.assert_allclose(fit.predict(table10), fit.fitted, rtol=1e-12)
    assert fit.predict_coded(np.zeros(4))[0] == pytest.approx(53.054, abs=1e-9)


def test_quadratic_matrix_reproduces_predictions(fit):
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, size=(5, 4))
    manual = (
        fit.coefficients["1"]
        + x @ fit.linear
        + np.einsum("ij,jk,ik->i", x, fit.quadratic_matrix, x)
    )
    np.testing.assert_allclose(fit.predict_coded(x), manual, rtol=1e-12)


def test_predict_missing_factor(fit):
    with pytest.raises(ConfigError, match=r"lacks factor\(s\) X4; the model needs X1, X2, X3, X4"):
        fit.predict({"X1": 0.45, "X2": 0.15, "X3": 0.815})


def test_too_few_runs(table10):
    with pytest.raises(StatsError, match=r"has 15 terms and needs at least 16 runs.*found 15"):
        fit_quadratic(table10.iloc[:15], FACTORS, "Y")


def test_singular_design_names_aliased_terms():
    # Two-level factorial (with a centre point): the squares are aliased with each other.
    corners = [(a, b) for a in (-1.0, 1.0) for b in (-1.0, 1.0)] * 2 + [(0.0, 0.0)] * 3
    frame = pd.DataFrame(corners, columns=["A", "B"])
    frame["y"] = np.arange(len(frame), dtype=float)
    with pytest.raises(StatsError, match=r"singular design.*B\^2 \(aliased with .*A\^2"):
        fit_quadratic(frame, ["A", "B"], "y")


def test_missing_column_lists_available(table10):
    with pytest.raises(ConfigError, match=r"'X5' not in the table; available columns: run, X1"):
        fit_quadratic(table10, ["X1", "X5"], "Y")


def test_nan_response_rejected(table10):
    broken = table10.copy()
    broken.loc[3, "Y"] = np.nan
    with pytest.raises(StatsError, match=r"column 'Y' has missing/non-numeric .* row\(s\) \[4\]"):
        fit_quadratic(broken, FACTORS, "Y")


@pytest.mark.parametrize(
    ("factors", "response", "coding", "message"),
    [
        (["X1", "X1"], "Y", None, "listed twice: X1"),
        (["X1", "Y"], "Y", None, "is also listed as a factor"),
        (FACTORS, "Y", {"X9": (0, 1)}, "levels given for X9"),
        (FACTORS, "Y", {"X1": (0.5, 0.5)}, "must differ"),
        ([], "Y", None, "at least one factor"),
    ],
)
def test_bad_options(table10, factors, response, coding, message):
    with pytest.raises(ConfigError, match=message):
        fit_quadratic(table10, factors, response, coding=coding)
