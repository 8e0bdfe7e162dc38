"""ANOVA of the Table 10 fit against Table 11 of Zhang et al. (2026) and against statsmodels."""

import csv
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cotcal.stats.anova import ANOVA_COLUMNS, anova_table, pure_error
from cotcal.stats.rsm import fit_quadratic
from cotcal.stats.table import read_table
from tests.printed import assert_printed

PAPER = Path(__file__).resolve().parents[2] / "data" / "paper"
FACTORS = ["X1", "X2", "X3", "X4"]
COLUMNS = ["X1_restitution", "X2_rolling", "X3_static", "X4_surface_energy", "Y_repose_deg"]


def paper_source_to_term(source: str) -> str:
    """Table 11 names ("X1X2", "X1^2") -> cotcal term names ("X1*X2", "X1^2")."""
    if len(source) == 4 and source.startswith("X") and source[2] == "X":
        return f"{source[:2]}*{source[2:]}"
    return source


def printed_rows():
    with open(PAPER / "table11_anova.csv", encoding="utf-8") as handle:
        lines = [line for line in handle if not line.startswith("#")]
    return list(csv.DictReader(lines))




@pytest.fixture(scope="module")
def table10() -> pd.DataFrame:
    frame = read_table(PAPER / "table10_bbd.csv", COLUMNS)
    return frame.rename(columns=dict(zip(COLUMNS, [*FACTORS, "Y"], strict=True)))


@pytest.fixture(scope="module")
def anova(table10) -> pd.DataFrame:
    return anova_table(fit_quadratic(table10, FACTORS, "Y"))


def test_columns_and_rows(anova):
    assert tuple(anova.columns) == ANOVA_COLUMNS
    assert list(anova["source"]) == [
        "Model", "X1", "X2", "X3", "X4", "X1*X2", "X1*X3", "X1*X4", "X2*X3", "X2*X4",
        "X3*X4", "X1^2", "X2^2", "X3^2", "X4^2", "Residual", "Lack of Fit", "Pure Error",
        "Cor Total",
    ]  # fmt: skip
    assert anova["df"].dtype.kind == "i"


@pytest.mark.parametrize("row", printed_rows(), ids=lambda row: row["source"])
def test_every_number_of_table11(anova, row):
    ours = anova.set_index("source").loc[paper_source_to_term(row["source"])]
    assert int(ours["df"]) == int(row["df"])
    for ours_column, printed_column in (("ss", "SS"), ("ms", "MS"), ("f", "F")):
        if row[printed_column]:
            assert_printed(float(ours[ours_column]), row[printed_column])
    if row["p"].startswith("<"):
        assert ours["p"] < float(row["p"][1:])
    elif row["p"]:
        assert_printed(float(ours["p"]), row["p"])


def test_pure_error_from_five_centre_points(table10):
    fit = fit_quadratic(table10, FACTORS, "Y")
    ss, df = pure_error(fit)
    centre = table10["Y"].iloc[24:].to_numpy()
    assert df == 4
    assert ss == pytest.approx(float(np.sum((centre - centre.mean()) ** 2)))


def test_no_replicates_no_lack_of_fit_rows(table10):
    fit = fit_quadratic(table10.iloc[:25], FACTORS, "Y")  # one centre point only
    sources = list(anova_table(fit)["source"])
    assert "Lack of Fit" not in sources and "Pure Error" not in sources
    assert sources[-2:] == ["Residual", "Cor Total"]


def test_against_statsmodels_type2_and_type3(table10, anova):
    # Independent computation (statsmodels 0.15), factors coded to -1/0/+1:
    #
    #   import statsmodels.formula.api as smf
    #   from statsmodels.stats.anova import anova_lm
    #   m = smf.ols("Y ~ (X1+X2+X3+X4)**2 + I(X1**2)+I(X2**2)+I(X3**2)+I(X4**2)", coded).fit()
    #   anova_lm(m, typ=3)
    #                 sum_sq    df          F  PR(>F)
    #   Intercept   14073.6346   1.0  3919.2321  0.0000
    #   X1            143.8669   1.0    40.0641  0.0000
    #   X2             37.5240   1.0    10.4497  0.0060
    #   X3              4.8387   1.0     1.3475  0.2651
    #   X4            611.6124   1.0   170.3221  0.0000
    #   X1:X2           0.0529   1.0     0.0147  0.9051
    #   X1:X3           1.1342   1.0     0.3159  0.5830
    #   X1:X4           3.1329   1.0     0.8725  0.3661
    #   X2:X3           0.0016   1.0     0.0004  0.9835
    #   X2:X4           3.9601   1.0     1.1028  0.3114
    #   X3:X4           5.0400   1.0     1.4035  0.2559
    #   I(X1 ** 2)     63.1724   1.0    17.5923  0.0009
    #   I(X2 ** 2)      0.2517   1.0     0.0701  0.7950
    #   I(X3 ** 2)     28.9333   1.0     8.0573  0.0131
    #   I(X4 ** 2)     44.6364   1.0    12.4304  0.0034
    #   Residual       50.2728  14.0        NaN     NaN
    #
    # typ=2 gives the same term rows for this design: in coded units the BBD makes the linear
    # and interaction columns orthogonal to each other and to the squares, so dropping a term
    # "alone" (type III, Design-Expert's partial SS) or "after all terms not containing it"
    # (type II) changes the residual SS by the same amount.
    smf = pytest.importorskip("statsmodels.formula.api")
    sm_anova = pytest.importorskip("statsmodels.stats.anova")
    coded = table10.copy()
    for name in FACTORS:
        low, high = table10[name].min(), table10[name].max()
        coded[name] = (table10[name] - (low + high) / 2) / ((high - low) / 2)
    model = smf.ols("Y ~ (X1+X2+X3+X4)**2 + I(X1**2)+I(X2**2)+I(X3**2)+I(X4**2)", coded).fit()
    ours = anova.set_index("source")
    for typ in (2, 3):
        reference = sm_anova.anova_lm(model, typ=typ)
        for label, row in reference.iterrows():
            if label == "Intercept":
                continue
            term = label.replace(":", "*").replace("I(", "").replace(" ** 2)", "^2")
            assert ours.loc[term, "ss"] == pytest.approx(row["sum_sq"], rel=1e-9, abs=1e-12)
            assert ours.loc[term, "df"] == row["df"]
            if term != "Residual":
                assert ours.loc[term, "f"] == pytest.approx(row["F"], rel=1e-9)
                assert ours.loc[term, "p"] == pytest.approx(row["PR(>F)"], rel=1e-7)
    assert ours.loc["Model", "f"] == pytest.approx(model.fvalue, rel=1e-10)
    assert ours.loc["Model", "p"] == pytest.approx(model.f_pvalue, rel=1e-7)
