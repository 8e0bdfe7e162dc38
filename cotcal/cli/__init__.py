"""cotcal's command line. Thin: parse options, call the library, map errors to exit codes.

Exit codes: 0 ok · 1 campaign finished with failures · 2 bad input · 3 LIGGGHTS missing ·
4 simulation failed · 5 unreadable output · 6 campaign locked · 130 interrupted.
"""

from __future__ import annotations

import sys
from typing import Annotated

import typer

from cotcal import __version__
from cotcal.cli.calibrate import app as calibrate_app
from cotcal.cli.checks import doctor, status
from cotcal.cli.coverage import coverage
from cotcal.cli.design import design_app
from cotcal.cli.fit import fit_app
from cotcal.cli.invert import invert_app
from cotcal.cli.measure import app as measure_app
from cotcal.cli.reproduce import report, reproduce
from cotcal.cli.run import plan, run
from cotcal.cli.simulate import simulate
from cotcal.cli.twin import app as twin_app

__all__ = ["app", "main"]

app = typer.Typer(
    name="cotcal",
    help=(
        "Calibrate DEM contact parameters of bulk materials with LIGGGHTS.\n\n"
        "\b\nTypical session:\n"
        "  cotcal doctor                            is LIGGGHTS usable?\n"
        "  cotcal plan cases/cotton.toml drop       runs, time step, wall time, disk\n"
        "  cotcal run drop cases/cotton.toml        sweep, fit, invert, verify\n"
        "  cotcal run incline cases/cotton.toml --use campaigns/cotton/drop\n"
        "  cotcal calibrate repose cases/cotton.toml   cohesive workflow (paper 2.5)\n"
        "  cotcal reproduce cases/cotton.toml       every stage, then report.html\n"
        "  cotcal fit rsm table.csv --response Y --factors A,B,C,D   statistics on any CSV"
    ),
    no_args_is_help=True,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
)
app.add_typer(design_app, name="design", help="Designs of experiments (Box–Behnken, steepest ascent, single factor).")
app.add_typer(fit_app, name="fit", help="Fit polynomial curves and quadratic response surfaces with ANOVA.")
app.add_typer(invert_app, name="invert", help="Solve a fitted curve or surface for a target response.")
app.add_typer(measure_app, name="measure", help="Measure responses from existing dumps and photos.")
app.add_typer(calibrate_app, name="calibrate", help="Staged calibrations: screen → ascent → BBD → fit → verify.")
app.add_typer(twin_app, name="twin", help="Twin experiments: calibrate against a simulated truth, check the recovery.")

def _version(value: bool) -> None:
    if value:
        typer.echo(f"cotcal {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="print the version and exit")] = False,
) -> None:
    """cotcal root options."""


for command in (doctor, plan, run, simulate, status, reproduce, report, coverage):
    app.command()(command)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)
