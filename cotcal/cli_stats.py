"""CLI sub-apps of the statistics stage: ``cotcal design``, ``cotcal fit``, ``cotcal invert``.

Thin layer: parse options, read the CSV table (with clear errors), call
:mod:`cotcal.design` / :mod:`cotcal.stats`, print a rich table or ``--json``.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer

from cotcal.cli_common import emit_json, handle_errors
from cotcal.design.coding import Factor
from cotcal.errors import ConfigError

if TYPE_CHECKING:  # pandas costs 0.2 s of start-up for every cotcal command; import it lazily
    import pandas as pd

__all__ = ["design_app", "fit_app", "invert_app", "read_table"]


def read_table(path: str | Path, columns: Sequence[str]) -> pd.DataFrame:
    """Read a CSV table and check that ``columns`` exist and hold numbers.

    Lines whose first non-blank character is ``#`` are comments (e.g. a ``# source: ...``
    line) and are skipped.

    Parameters
    ----------
    path : str or Path
        CSV file with a header row.
    columns : sequence of str
        Columns that must be present and numeric in every row.

    Returns
    -------
    pandas.DataFrame
        All columns of the file; the requested ones converted to float.

    Raises
    ------
    ConfigError
        Missing/unreadable file, missing column (the message lists the available ones),
        empty or non-numeric cell (the message gives row, file line and column).
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            f"table {path}: file not found (expected a CSV file with a header row); check the path"
        )
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"table {path}: cannot be read as UTF-8 text ({err})") from err
    kept_lines: list[str] = []
    line_numbers: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        kept_lines.append(line)
        line_numbers.append(number)
    if not kept_lines:
        raise ConfigError(
            f"table {path}: no header row found (the file is empty or only has # comments); "
            "expected a CSV header such as 'x,y'"
        )
    try:
        frame = pd.read_csv(io.StringIO("\n".join(kept_lines)), dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise ConfigError(f"table {path}: not a valid CSV table ({err})") from err
    frame.columns = [str(c).strip() for c in frame.columns]
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ConfigError(
            f"table {path}: column(s) {', '.join(repr(c) for c in missing)} not found; "
            f"available columns: {', '.join(frame.columns)}; fix the column name option"
        )
    if frame.empty:
        raise ConfigError(f"table {path}: header found but no data rows")
    for column in columns:
        raw = frame[column].astype(str).str.strip()
        numbers = pd.to_numeric(raw, errors="coerce")
        bad = np.flatnonzero(numbers.isna().to_numpy() | ~np.isfinite(numbers.to_numpy()))
        if bad.size:
            row = int(bad[0])
            found = raw.iloc[row]
            what = "an empty cell" if found == "" else f"{found!r}"
            raise ConfigError(
                f"table {path}: column {column!r}, data row {row + 1} (file line "
                f"{line_numbers[row + 1]}): found {what}, expected a finite number"
                + (f" ({bad.size} such cells in this column)" if bad.size > 1 else "")
                + "; fix the cell or delete the row (a failed run)"
            )
        frame[column] = numbers.astype(float)
    return frame


# ----------------------------------------------------------------------------------------------
# option parsing


def _number(text: str, option: str, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ConfigError(f"option {option}: value {text!r} for {name!r} is not a finite number")
    return value


def _split_items(values: Sequence[str] | str | None) -> list[str]:
    """``["A=1,B=2", "C=3"]`` -> ``["A=1", "B=2", "C=3"]`` (comma-separated and repeatable)."""
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    return [item.strip() for value in values for item in value.split(",") if item.strip()]


def parse_assignments(values: Sequence[str] | str | None, option: str) -> dict[str, float]:
    """``"X1=0.75,X2=0.1"`` -> ``{"X1": 0.75, "X2": 0.1}``; ConfigError naming the option."""
    result: dict[str, float] = {}
    for item in _split_items(values):
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"option {option}: {item!r} is not NAME=VALUE (e.g. X1=0.75)")
        if name in result:
            raise ConfigError(f"option {option}: {name!r} given twice")
        result[name] = _number(text.strip(), option, name)
    return result


def parse_levels(values: Sequence[str] | str | None, option: str) -> dict[str, tuple[float, float]]:
    """``"X1=0.51:0.39"`` -> ``{"X1": (0.51, 0.39)}`` (level −1 : level +1)."""
    result: dict[str, tuple[float, float]] = {}
    for item in _split_items(values):
        name, sep, text = item.partition("=")
        name = name.strip()
        low, colon, high = text.partition(":")
        if not sep or not name or not colon:
            raise ConfigError(
                f"option {option}: {item!r} is not NAME=LOW:HIGH (e.g. X1=0.39:0.51; LOW is "
                "coded -1, HIGH +1, so X1=0.51:0.39 reverses the coding)"
            )
        if name in result:
            raise ConfigError(f"option {option}: {name!r} given twice")
        result[name] = (_number(low.strip(), option, name), _number(high.strip(), option, name))
    return result


def _parse_names(text: str, option: str) -> list[str]:
    names = _split_items(text)
    if not names:
        raise ConfigError(f"option {option}: no column names given (e.g. {option} A,B,C)")
    return names


def _coding_payload(coding: dict[str, Factor]) -> dict[str, dict[str, float]]:
    return {
        name: {
            "low": factor.low,
            "high": factor.high,
            "center": factor.center,
            "half_range": factor.half_range,
        }
        for name, factor in coding.items()
    }


def _print_frame(frame: pd.DataFrame, title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    typer.echo(title)
    table = Table()
    for column in frame.columns:
        table.add_column(str(column), justify="right")
    for row in frame.itertuples(index=False):
        table.add_row(*[_format_cell(v) for v in row])
    Console().print(table)


def _format_cell(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return "" if not math.isfinite(value) else f"{value:.6g}"
    return str(value)


def _write_csv(frame: pd.DataFrame, out: Path | None) -> str | None:
    if out is None:
        return None
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(out, index=False)
    except OSError as err:
        raise ConfigError(f"option --out: cannot write {out} ({err})") from err
    return str(out)


# ----------------------------------------------------------------------------------------------
# cotcal design

design_app = typer.Typer(
    no_args_is_help=True,
    rich_markup_mode=None,
    help="Designs of experiments: Box–Behnken, steepest ascent, single factor.",
)

JsonOpt = Annotated[bool, typer.Option("--json", help="print machine-readable JSON to stdout")]
OutOpt = Annotated[
    Path | None, typer.Option("--out", help="also write the design to this CSV file")
]


def _emit_design(
    kind: str, table: pd.DataFrame, out: Path | None, json_out: bool, extra: dict | None = None
) -> None:
    written = _write_csv(table, out)
    if json_out:
        payload = {
            "design": kind,
            **(extra or {}),
            "n_runs": len(table),
            "runs": table.to_dict(orient="records"),
            "out": written,
        }
        emit_json(payload)
        return
    _print_frame(table, f"{kind} design ({len(table)} runs)")
    if written:
        typer.echo(f"written: {written}")


@design_app.command("box-behnken")
@handle_errors
def design_box_behnken(
    factor: Annotated[
        list[str],
        typer.Option(
            "--factor",
            help="NAME=LOW:HIGH, natural values of levels -1 and +1 (repeat per factor, 3..7); "
            "LOW > HIGH reverses the coding",
            show_default=False,
        ),
    ],
    center: Annotated[int, typer.Option("--center", help="number of centre points")] = 3,
    out: OutOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Box–Behnken design (3–7 factors) in natural and coded units (coded columns: NAME_coded).

    Example: cotcal design box-behnken --factor A=0:1 --factor B=10:20 --factor C=5:3 --out d.csv

    (Table 10 of the paper: four --factor options with Table 9's levels and --center 5.)
    """
    from cotcal.design.doe import box_behnken, design_table

    levels = parse_levels(factor, "--factor")
    factors = [Factor(name, low, high) for name, (low, high) in levels.items()]
    table = design_table(box_behnken(len(factors), n_center=center), factors)
    _emit_design(
        "box-behnken",
        table,
        out,
        json_out,
        {"factors": _coding_payload({f.name: f for f in factors})},
    )


@design_app.command("steepest-ascent")
@handle_errors
def design_steepest_ascent(
    start: Annotated[
        str,
        typer.Option(
            "--start", help="NAME=VALUE,... first run (natural units)", show_default=False
        ),
    ],
    step: Annotated[
        str, typer.Option("--step", help="NAME=DELTA,... change per step", show_default=False)
    ],
    steps: Annotated[
        int,
        typer.Option("--steps", help="steps after the start (runs = steps+1)", show_default=False),
    ],
    out: OutOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Path of steepest ascent: run i is START + i·STEP, i = 0..STEPS.

    Example: cotcal design steepest-ascent --start X1=0.75,X4=0.5 --step X1=-0.06,X4=0.2 --steps 10

    (Table 8 of the paper: 11 runs.)
    """
    from cotcal.design.doe import steepest_ascent

    table = steepest_ascent(
        parse_assignments(start, "--start"), parse_assignments(step, "--step"), steps
    )
    _emit_design("steepest-ascent", table, out, json_out)


@design_app.command("single-factor")
@handle_errors
def design_single_factor(
    base: Annotated[
        str, typer.Option("--base", help="NAME=VALUE,... factors held constant", show_default=False)
    ],
    factor: Annotated[str, typer.Option("--factor", help="the factor varied", show_default=False)],
    values: Annotated[
        str, typer.Option("--values", help="v1,v2,... its values", show_default=False)
    ],
    out: OutOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """One factor at a time: BASE with FACTOR set to each of VALUES.

    Example: cotcal design single-factor --base X1=0.15,X2=0.2,X3=1.16 --factor X4 --values 0,0.5,1

    (Table 6 of the paper, runs 1-3.)
    """
    from cotcal.design.doe import single_factor

    numbers = [_number(v, "--values", factor) for v in _split_items(values)]
    table = single_factor(parse_assignments(base, "--base"), factor, numbers)
    _emit_design("single-factor", table, out, json_out)


# ----------------------------------------------------------------------------------------------
# cotcal fit

fit_app = typer.Typer(
    no_args_is_help=True,
    rich_markup_mode=None,
    help="Fit polynomial curves and quadratic response surfaces (with ANOVA) to a CSV table.",
)

TableArg = Annotated[
    Path,
    typer.Argument(help="CSV table with a header row ('#' lines are comments)", show_default=False),
]
XOpt = Annotated[str, typer.Option("--x", help="column of the parameter (x)", show_default=False)]
YOpt = Annotated[str, typer.Option("--y", help="column of the response (y)", show_default=False)]
DegreeOpt = Annotated[int, typer.Option("--degree", help="polynomial degree")]
PlotOpt = Annotated[Path | None, typer.Option("--plot", help="write a PNG figure to this file")]
ResponseOpt = Annotated[str, typer.Option("--response", help="response column", show_default=False)]
FactorsOpt = Annotated[
    str,
    typer.Option("--factors", help="factor columns, comma-separated: A,B,C,D", show_default=False),
]
LevelsOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--levels",
        help="NAME=LOW:HIGH,... natural values coded -1 and +1 (default: column min/max); "
        "LOW > HIGH reverses a factor",
    ),
]


def _curve_payload(fit, x_name: str) -> dict[str, Any]:
    coefficients = {"1": fit.coefficients[0]}
    for power, value in enumerate(fit.coefficients[1:], start=1):
        coefficients[x_name if power == 1 else f"{x_name}^{power}"] = value
    return {
        "coefficients": coefficients,
        "r2": fit.r2,
        "n": fit.n,
        "x_range": list(fit.x_range),
        "degree": fit.degree,
    }


def _load_curve(table: Path, x: str, y: str, degree: int):
    from cotcal.stats.curve import fit_polynomial

    frame = read_table(table, [x, y])
    return frame, fit_polynomial(frame[x].to_numpy(), frame[y].to_numpy(), degree=degree)


@fit_app.command("curve")
@handle_errors
def fit_curve(
    table: TableArg,
    x: XOpt,
    y: YOpt,
    degree: DegreeOpt = 2,
    plot: PlotOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Least-squares polynomial y = a0 + a1·x + a2·x² (coefficients keyed "1", X, "X^2").

    Example: cotcal fit curve table3.csv --x e_pair1 --y h1_mm --json
    """
    import pandas as pd

    frame, fit = _load_curve(table, x, y, degree)
    payload = _curve_payload(fit, x)
    payload["equation"] = fit.equation(x, y)
    if plot is not None:
        from cotcal.stats.plots import plot_curve

        payload["plot"] = str(plot_curve(fit, frame[x], frame[y], path=plot, xlabel=x, ylabel=y))
    if json_out:
        emit_json(payload)
        return
    rows = pd.DataFrame(
        {
            "term": list(payload["coefficients"]),
            "coefficient": list(payload["coefficients"].values()),
        }
    )
    typer.echo(f"{payload['equation']}   R² = {fit.r2:.4f}, n = {fit.n}")
    _print_frame(rows, "coefficients")


def _load_rsm(table: Path, response: str, factors: str, levels: list[str] | None):
    from cotcal.stats.rsm import fit_quadratic

    names = _parse_names(factors, "--factors")
    frame = read_table(table, [*names, response])
    coding = parse_levels(levels, "--levels")
    unknown = [name for name in coding if name not in names]
    if unknown:
        raise ConfigError(
            f"option --levels: {', '.join(unknown)} is not in --factors ({', '.join(names)})"
        )
    return frame, fit_quadratic(frame, names, response, coding=coding)


def _rsm_payload(fit) -> dict[str, Any]:
    from cotcal.stats.anova import anova_table

    anova = anova_table(fit)
    return {
        "response": fit.response,
        "factors": list(fit.factors),
        "coding": _coding_payload(fit.coding),
        "coefficients": dict(fit.coefficients),
        "anova": anova.to_dict(orient="records"),
        "n": fit.n,
        "residual_df": fit.residual_df,
        "sigma2": fit.sigma2,
        "r2": fit.r2,
        "r2_adj": fit.r2_adj,
        "r2_pred": fit.r2_pred,
        "press": fit.press,
        "cv_percent": fit.cv_percent,
        "adeq_precision": fit.adeq_precision,
        "std_dev": fit.std_dev,
        "mean": fit.mean,
    }


@fit_app.command("rsm")
@handle_errors
def fit_rsm(
    table: TableArg,
    response: ResponseOpt,
    factors: FactorsOpt,
    levels: LevelsOpt = None,
    plot: PlotOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Full quadratic response surface in coded units, with ANOVA (Design-Expert layout).

    Terms are named "1", "A", "A*B", "A^2". --plot F.png writes the contour grid of every
    factor pair (others at the centre) and F_pred_vs_actual.png.

    Example: cotcal fit rsm table10.csv --response Y --factors X1,X2,X3,X4 --levels X1=0.51:0.39
    """
    import pandas as pd

    frame, fit = _load_rsm(table, response, factors, levels)
    payload = _rsm_payload(fit)
    if plot is not None:
        from cotcal.stats.plots import plot_pred_vs_actual, plot_rsm

        plot = Path(plot)
        companion = plot.with_name(f"{plot.stem}_pred_vs_actual{plot.suffix or '.png'}")
        payload["plots"] = [
            str(plot_rsm(fit, None, plot)),
            str(plot_pred_vs_actual(fit, frame, companion)),
        ]
    if json_out:
        emit_json(payload)
        return
    coefficients = pd.DataFrame(
        {"term": list(fit.coefficients), "coefficient (coded)": list(fit.coefficients.values())}
    )
    _print_frame(coefficients, f"{response}: quadratic model in coded units")
    _print_frame(pd.DataFrame(payload["anova"]), "ANOVA (partial sums of squares)")
    labels = ["R²", "adj. R²", "pred. R²", "Adeq Precision", "Std. Dev.", "Mean", "C.V. %"]
    values = [
        fit.r2,
        fit.r2_adj,
        fit.r2_pred,
        fit.adeq_precision,
        fit.std_dev,
        fit.mean,
        fit.cv_percent,
    ]
    _print_frame(pd.DataFrame({"statistic": labels, "value": values}), "fit statistics")


# ----------------------------------------------------------------------------------------------
# cotcal invert

invert_app = typer.Typer(
    no_args_is_help=True,
    rich_markup_mode=None,
    help="Solve a fitted curve or response surface for a target (measured) response.",
)

TargetOpt = Annotated[
    float,
    typer.Option(
        "--target", help="target response value (e.g. the measured one)", show_default=False
    ),
]


@invert_app.command("curve")
@handle_errors
def invert_curve_command(
    table: TableArg,
    x: XOpt,
    y: YOpt,
    target: TargetOpt,
    degree: DegreeOpt = 2,
    plot: PlotOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Fit y(x) and solve y(x) = TARGET: the real root nearest the sampled x range.

    "extrapolated" is true when that root lies outside the sampled range.

    Example: cotcal invert curve table3.csv --x e_pair1 --y h1_mm --target 26.3 --json
    """
    from cotcal.stats.curve import invert_curve

    frame, fit = _load_curve(table, x, y, degree)
    inversion = invert_curve(fit, target)
    payload = {
        "x": inversion.x,
        "roots": list(inversion.roots),
        "extrapolated": inversion.extrapolated,
        "range": list(inversion.range),
        "target": target,
        **_curve_payload(fit, x),
    }
    if plot is not None:
        from cotcal.stats.plots import plot_curve

        payload["plot"] = str(
            plot_curve(
                fit,
                frame[x],
                frame[y],
                path=plot,
                target=target,
                solution=inversion,
                xlabel=x,
                ylabel=y,
            )
        )
    if json_out:
        emit_json(payload)
        return
    note = "  (EXTRAPOLATED: outside the sampled range)" if inversion.extrapolated else ""
    typer.echo(f"{fit.equation(x, y)}   R² = {fit.r2:.4f}")
    typer.echo(f"{x} = {inversion.x:.6g} gives {y} = {target:g}{note}")
    typer.echo(
        f"real roots: {', '.join(f'{r:.6g}' for r in inversion.roots)}; "
        f"sampled {x} range: {inversion.range[0]:g} .. {inversion.range[1]:g}"
    )


@invert_app.command("rsm")
@handle_errors
def invert_rsm_command(
    table: TableArg,
    response: ResponseOpt,
    factors: FactorsOpt,
    target: TargetOpt,
    levels: LevelsOpt = None,
    fix: Annotated[
        list[str] | None,
        typer.Option("--fix", help="NAME=VALUE pins a factor (natural units; repeatable)"),
    ] = None,
    bounds: Annotated[
        list[str] | None,
        typer.Option(
            "--bounds",
            help="NAME=LOW:HIGH natural search range (default: the design levels, coded -1..1)",
        ),
    ] = None,
    plot: PlotOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Fit the quadratic surface and find the point nearest the design centre with ŷ = TARGET.

    Searches inside the coded box [-1, 1] (or --bounds); fails with the reachable range if
    the target cannot be reached.

    Example: cotcal invert rsm t.csv --response Y --factors A,B,C,D --target 47.46 --fix B=0.14
    """
    import pandas as pd

    from cotcal.stats.invert import invert_rsm

    frame, fit = _load_rsm(table, response, factors, levels)
    solution = invert_rsm(
        fit, target, fixed=parse_assignments(fix, "--fix"), bounds=parse_levels(bounds, "--bounds")
    )
    payload = {
        "solution": solution.solution,
        "predicted": solution.predicted,
        "coded": solution.coded,
        "target": target,
        "reachable": list(solution.reachable),
    }
    if plot is not None:
        from cotcal.stats.plots import plot_rsm

        payload["plot"] = str(plot_rsm(fit, solution, plot))
    if json_out:
        emit_json(payload)
        return
    rows = pd.DataFrame(
        {
            "factor": list(solution.solution),
            "natural": list(solution.solution.values()),
            "coded": list(solution.coded.values()),
        }
    )
    _print_frame(rows, f"{response} = {solution.predicted:.6g} (target {target:g})")
    typer.echo(
        f"reachable inside the box: {solution.reachable[0]:.6g} .. {solution.reachable[1]:.6g}"
    )
