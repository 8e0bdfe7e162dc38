"""CLI sub-apps ``design``, ``fit``, ``invert`` via typer's CliRunner (no subprocess)."""

import json
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from cotcal.cli.design import design_app
from cotcal.cli.fit import fit_app
from cotcal.cli.invert import invert_app
from cotcal.cli.tables import parse_levels
from cotcal.errors import ConfigError
from cotcal.stats.table import read_table
from tests.printed import assert_printed

PAPER = Path(__file__).resolve().parents[2] / "data" / "paper"
TABLE3 = str(PAPER / "table3_restitution.csv")
TABLE10 = str(PAPER / "table10_bbd.csv")
FACTORS = "X1_restitution,X2_rolling,X3_static,X4_surface_energy"
TABLE9_LEVELS = [
    "--levels",
    "X1_restitution=0.51:0.39,X2_rolling=0.14:0.16,X3_static=0.74:0.89",
    "--levels",
    "X4_surface_energy=1.3:1.7",
]

runner = CliRunner()


def invoke_json(app, args):
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def invoke_error(app, args):
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    return result.stderr


# --- fit / invert curve -------------------------------------------------------------------


def test_fit_curve_json():
    payload = invoke_json(fit_app, ["curve", TABLE3, "--x", "e_pair1", "--y", "h1_mm"])
    assert list(payload["coefficients"]) == ["1", "e_pair1", "e_pair1^2"]
    assert_printed(payload["coefficients"]["e_pair1^2"], "-189.773")
    assert_printed(payload["r2"], "0.9956")
    assert payload["x_range"] == [0.25, 0.34]


def test_fit_curve_readable_output():
    result = runner.invoke(fit_app, ["curve", TABLE3, "--x", "e_pair1", "--y", "h1_mm"])
    assert result.exit_code == 0
    assert "h1_mm = -189.8 e_pair1^2 + 262.3 e_pair1 - 23.67" in result.stdout


def test_invert_curve_json():
    args = ["curve", TABLE3, "--x", "e_pair2", "--y", "h2_mm", "--target", "32.5"]
    payload = invoke_json(invert_app, args)
    assert {"x", "roots", "extrapolated", "range"} <= set(payload)
    assert round(payload["x"], 3) == 0.364
    assert payload["extrapolated"] is True  # 0.3643 > 0.36, the largest simulated e
    assert payload["range"] == [0.27, 0.36]


def test_curve_plot_written(tmp_path):
    plot = tmp_path / "curve.png"
    args = ["curve", TABLE3, "--x", "e_pair1", "--y", "h1_mm", "--target", "26.3"]
    payload = invoke_json(invert_app, [*args, "--plot", str(plot)])
    assert payload["plot"] == str(plot)
    assert plot.stat().st_size > 1000


def test_invert_curve_unreachable_target():
    args = ["curve", TABLE3, "--x", "e_pair1", "--y", "h1_mm", "--target", "200"]
    assert "no real x gives the target 200" in invoke_error(invert_app, args)


# --- fit / invert rsm ---------------------------------------------------------------------


def test_fit_rsm_json_keys_and_values():
    args = ["rsm", TABLE10, "--response", "Y_repose_deg", "--factors", FACTORS, *TABLE9_LEVELS]
    payload = invoke_json(fit_app, args)
    for key in (
        "coding",
        "coefficients",
        "anova",
        "r2",
        "r2_adj",
        "r2_pred",
        "cv_percent",
        "adeq_precision",
        "std_dev",
        "mean",
    ):
        assert key in payload
    assert payload["coding"]["X1_restitution"]["center"] == pytest.approx(0.45)
    assert payload["coding"]["X1_restitution"]["half_range"] == pytest.approx(-0.06)
    assert payload["coefficients"]["X1_restitution"] == pytest.approx(3.4625, abs=1e-4)
    assert set(payload["anova"][0]) == {"source", "ss", "df", "ms", "f", "p"}
    sources = [row["source"] for row in payload["anova"]]
    assert sources[0] == "Model" and sources[-3:] == ["Lack of Fit", "Pure Error", "Cor Total"]
    assert payload["anova"][-1]["ms"] is None  # NaN -> null
    assert_printed(payload["r2"], "0.9481")


def test_fit_rsm_plots(tmp_path):
    plot = tmp_path / "rsm.png"
    args = ["rsm", TABLE10, "--response", "Y_repose_deg", "--factors", FACTORS]
    payload = invoke_json(fit_app, [*args, "--plot", str(plot)])
    assert payload["plots"] == [str(plot), str(tmp_path / "rsm_pred_vs_actual.png")]
    assert all(Path(p).stat().st_size > 1000 for p in payload["plots"])


def test_invert_rsm_json_with_fix(tmp_path):
    args = [
        "rsm",
        TABLE10,
        "--response",
        "Y_repose_deg",
        "--factors",
        FACTORS,
        "--target",
        "47.46",
        "--fix",
        "X2_rolling=0.14",
        "--plot",
        str(tmp_path / "s.png"),
    ]
    payload = invoke_json(invert_app, args)
    assert {"solution", "predicted", "coded"} <= set(payload)
    assert payload["predicted"] == pytest.approx(47.46, abs=1e-6)
    assert payload["solution"]["X2_rolling"] == pytest.approx(0.14)
    assert list(payload["solution"]) == FACTORS.split(",")


def test_invert_rsm_unreachable():
    args = ["rsm", TABLE10, "--response", "Y_repose_deg", "--factors", FACTORS, "--target", "80"]
    message = invoke_error(invert_app, args)
    assert "cannot be reached" in message and "between 29.866 and 59.19" in message


def test_readable_rsm_output():
    args = ["rsm", TABLE10, "--response", "Y_repose_deg", "--factors", FACTORS, "--target", "47.46"]
    result = runner.invoke(invert_app, args)
    assert result.exit_code == 0, result.output
    assert "reachable inside the box" in result.stdout


# --- design -------------------------------------------------------------------------------


def test_design_box_behnken_csv_and_json(tmp_path):
    out = tmp_path / "bbd.csv"
    args = [
        "box-behnken",
        "--factor",
        "X1=0.51:0.39",
        "--factor",
        "X2=0.14:0.16",
        "--factor",
        "X3=0.74:0.89",
        "--factor",
        "X4=1.3:1.7",
        "--center",
        "5",
        "--out",
        str(out),
    ]
    payload = invoke_json(design_app, args)
    assert payload["n_runs"] == 29 and payload["out"] == str(out)
    frame = pd.read_csv(out)
    assert list(frame.columns) == [
        "run",
        "X1",
        "X2",
        "X3",
        "X4",
        "X1_coded",
        "X2_coded",
        "X3_coded",
        "X4_coded",
    ]
    assert frame.loc[0, "X1"] == 0.51 and frame.loc[0, "X1_coded"] == -1


def test_design_steepest_ascent():
    args = [
        "steepest-ascent",
        "--start",
        "X1=0.75,X4=0.5",
        "--step",
        "X1=-0.06,X4=0.2",
        "--steps",
        "10",
    ]
    payload = invoke_json(design_app, args)
    assert payload["n_runs"] == 11
    assert payload["runs"][5] == {"run": 6, "X1": 0.45, "X4": 1.5}


def test_design_single_factor_readable():
    args = ["single-factor", "--base", "X1=0.15,X2=0.2", "--factor", "X4", "--values", "0,0.5,1"]
    result = runner.invoke(design_app, args)
    assert result.exit_code == 0, result.output
    assert "single-factor design (3 runs)" in result.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["box-behnken", "--factor", "A=0:1", "--factor", "B=0:1"], "3 to 7 factors, found k=2"),
        (["box-behnken", "--factor", "A=0-1"], "is not NAME=LOW:HIGH"),
        (["box-behnken", "--factor", "A=0:x"], "value 'x' for 'A' is not a finite number"),
        (["steepest-ascent", "--start", "A=1", "--step", "A", "--steps", "2"], "is not NAME=VALUE"),
        (["single-factor", "--base", "A=1", "--factor", "B", "--values", "1,b"], "'b' for 'B'"),
    ],
)
def test_design_option_errors(args, message):
    assert message in invoke_error(design_app, args)


# --- CSV errors ---------------------------------------------------------------------------


@pytest.fixture
def bad_tables(tmp_path):
    def write(name, text):
        path = tmp_path / name
        path.write_text(text)
        return str(path)

    return write


def test_missing_file(tmp_path):
    missing = str(tmp_path / "nope.csv")
    message = invoke_error(fit_app, ["curve", missing, "--x", "a", "--y", "b"])
    assert "nope.csv: file not found" in message


def test_missing_column_lists_available():
    message = invoke_error(fit_app, ["curve", TABLE3, "--x", "e", "--y", "h1_mm"])
    assert "column(s) 'e' not found; available columns: group, e_pair1, h1_mm" in message


def test_non_numeric_cell_names_row_and_column(bad_tables):
    path = bad_tables("bad.csv", "# comment line\nx,y\n1,2\n2,abc\n3,5\n")
    message = invoke_error(fit_app, ["curve", path, "--x", "x", "--y", "y"])
    assert "column 'y', data row 2 (file line 4): found 'abc', expected a finite number" in message


def test_too_few_runs(bad_tables):
    path = bad_tables("few.csv", "A,B,Y\n-1,-1,1\n1,-1,2\n-1,1,3\n1,1,4\n0,0,5\n0,0,6\n")
    message = invoke_error(fit_app, ["rsm", path, "--response", "Y", "--factors", "A,B"])
    assert "needs at least 7 runs" in message and "found 6 runs" in message


def test_singular_design(bad_tables):
    rows = "".join(
        f"{a},{b},{a + b + 0.1 * i}\n"
        for i, (a, b) in enumerate([(-1, -1), (1, -1), (-1, 1), (1, 1)] * 2)
    )
    path = bad_tables("sing.csv", "A,B,Y\n" + rows)
    message = invoke_error(fit_app, ["rsm", path, "--response", "Y", "--factors", "A,B"])
    assert "singular design" in message and "aliased with" in message


def test_levels_for_unknown_factor():
    args = [
        "rsm",
        TABLE10,
        "--response",
        "Y_repose_deg",
        "--factors",
        FACTORS,
        "--levels",
        "X9=0:1",
    ]
    assert "--levels: X9 is not in --factors" in invoke_error(fit_app, args)


def test_read_table_skips_comments_and_checks_empty_cells(bad_tables):
    path = bad_tables("c.csv", "# source: somewhere\n  # indented comment\nx,y\n1,\n")
    with pytest.raises(
        ConfigError, match=r"column 'y', data row 1 \(file line 4\): found an empty"
    ):
        read_table(path, ["x", "y"])
    assert read_table(path, ["x"])["x"].tolist() == [1.0]


def test_read_table_only_comments(bad_tables):
    with pytest.raises(ConfigError, match="no header row found"):
        read_table(bad_tables("e.csv", "# nothing\n"), ["x"])


def test_parse_levels_reversed_and_errors():
    assert parse_levels(["A=0.51:0.39,B=-1:1"], "--levels") == {"A": (0.51, 0.39), "B": (-1, 1)}
    with pytest.raises(ConfigError, match="'A' given twice"):
        parse_levels(["A=0:1", "A=1:2"], "--levels")
