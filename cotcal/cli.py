"""cotcal's command line. Thin: parse options, call the library, map errors to exit codes.

Exit codes: 0 ok · 1 campaign finished with failures · 2 bad input · 3 LIGGGHTS missing ·
4 simulation failed · 5 unreadable output · 6 campaign locked · 130 interrupted.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from cotcal import __version__
from cotcal.cli_calibrate import app as calibrate_app
from cotcal.cli_common import emit_json, handle_errors
from cotcal.cli_measure import app as measure_app
from cotcal.cli_stats import design_app, fit_app, invert_app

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

CaseArg = Annotated[Path, typer.Argument(help="case file, e.g. cases/cotton.toml", show_default=False)]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="override a case key: --set tests.drop.duration=0.5 (repeatable)"),
]
LiggghtsOpt = Annotated[
    str | None, typer.Option("--liggghts", help="LIGGGHTS executable (else $COTCAL_LIGGGHTS, PATH)")
]
JsonOpt = Annotated[bool, typer.Option("--json", help="print the machine-readable summary to stdout")]
UseOpt = Annotated[
    list[Path] | None,
    typer.Option("--use", help="take calibrated values from an earlier campaign's summary.json "
                               "(or its directory), e.g. --use campaigns/cotton/drop (repeatable)"),
]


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


@app.command()
@handle_errors
def doctor(liggghts: LiggghtsOpt = None, json_out: JsonOpt = False) -> None:
    """Check that LIGGGHTS is installed and runs every feature cotcal's decks use.

    Runs one tiny deck per feature (hertz, sjkr cohesion, rolling friction, multisphere,
    mesh/surface, move/mesh) and exits non-zero with the install command if one fails.
    """
    from cotcal.config import resolve_executable
    from cotcal.doctor import check_features

    exe = resolve_executable(liggghts)
    report = check_features(exe)
    if json_out:
        emit_json(report)
    else:
        typer.echo(f"LIGGGHTS: {report['executable']}  ({report['version']})")
        for name, item in report["features"].items():
            mark = "ok " if item["ok"] else "FAIL"
            typer.echo(f"  [{mark}] {name:<16} {item.get('detail', '')}")
    if not report["ok"]:
        typer.echo("Some features are missing: sudo apt-get install -y liggghts", err=True)
        raise typer.Exit(3)


@app.command()
@handle_errors
def plan(case: CaseArg,
         test: Annotated[str, typer.Argument(help="virtual test: drop | incline | roll | repose | spread")],
         set_: SetOpt = None, json_out: JsonOpt = False) -> None:
    """Show what `cotcal run TEST CASE` will cost: runs, atoms, time step, steps, wall time, disk.

    Example: cotcal plan cases/cotton.toml drop
    """
    from cotcal.config import load_case
    from cotcal.vtests import get_test

    loaded = load_case(case, set_)
    rows = get_test(test).plan(loaded)
    jobs = os.cpu_count() or 1
    total_runs = sum(r["runs"] for r in rows)
    total_cpu = sum(r["runs"] * r["est_wall_s_per_run"] for r in rows)
    payload = {"test": test, "case": str(case), "setups": rows, "total_runs": total_runs,
               "est_cpu_s": total_cpu, "est_wall_s": total_cpu / jobs, "jobs": jobs,
               "est_disk_mb": sum(r["runs"] * r["disk_mb_per_run"] for r in rows)}
    if json_out:
        emit_json(payload)
        return
    from rich.console import Console
    from rich.table import Table

    # one column per setup, one row per quantity: readable in an 80-column terminal
    table = Table(title=f"plan: {test} on {case}")
    table.add_column("quantity")
    for row in rows:
        table.add_column(str(row.get("setup", "")), justify="right")
    for key in rows[0]:
        if key == "setup":
            continue
        table.add_row(key.replace("_", " "),
                      *[f"{r.get(key):.4g}" if isinstance(r.get(key), float) else str(r.get(key))
                        for r in rows])
    console = Console()
    console.print(table)
    console.print(f"{total_runs} runs, ≈ {total_cpu:.0f} CPU-s, ≈ {total_cpu / jobs:.0f} s wall "
                  f"on {jobs} cores, ≈ {payload['est_disk_mb']:.1f} MB on disk")


@app.command()
@handle_errors
def run(
    test: Annotated[str, typer.Argument(help="virtual test: drop | incline | roll | spread (repose: "
                                             "use `cotcal calibrate repose`)")],
    case: CaseArg,
    out: Annotated[Path | None, typer.Option(help="campaign directory [default: campaigns/<case>/<test>]")] = None,
    jobs: Annotated[int | None, typer.Option(min=1, help="LIGGGHTS runs in parallel [default: cores]")] = None,
    set_: SetOpt = None,
    use: UseOpt = None,
    liggghts: LiggghtsOpt = None,
    timeout: Annotated[float | None, typer.Option(help="per-run timeout, s")] = None,
    drop_failed: Annotated[bool, typer.Option(help="fit the successful points when some failed")] = False,
    retry_failed: Annotated[bool, typer.Option(help="re-run points recorded as failed")] = False,
    verify: Annotated[bool, typer.Option(help="re-run LIGGGHTS at the calibrated value")] = True,
    plots: Annotated[bool, typer.Option(help="write PNG plots")] = True,
    progress: Annotated[bool, typer.Option(help="progress bar on stderr")] = True,
    executor: Annotated[str, typer.Option(help="where points run: local | dask")] = "local",
    scheduler: Annotated[str | None, typer.Option(help="Dask scheduler address, with --executor dask")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Run a virtual test's calibration campaign: sweep → fit → invert measured value → verify.

    Every simulation runs in OUT/runs/<hash>/; finished points are reused when you run the same
    command again (interrupt it any time). Writes OUT/results.csv (one row per simulation),
    OUT/summary.json (fits, inversions, verification, warnings) and one PNG per setup.

    Example: cotcal run drop cases/cotton.toml --jobs 2
    """
    from cotcal.campaign import run_test_campaign
    from cotcal.config import calibrated_overrides, load_case, resolve_executable
    from cotcal.executors import make_executor
    from cotcal.runner import RunnerSettings
    from cotcal.vtests import get_test

    loaded = load_case(case, calibrated_overrides(use) + list(set_ or []))
    module = get_test(test)
    exe = resolve_executable(liggghts, loaded)
    out_dir = out or Path("campaigns") / loaded.case.name / test
    settings = RunnerSettings(executable=exe, timeout_s=timeout or loaded.liggghts.timeout_s,
                              mpi_ranks=loaded.liggghts.mpi_ranks)
    summary = run_test_campaign(
        test, loaded, out_dir, settings,
        make_executor(executor, jobs or os.cpu_count() or 1, scheduler), progress=progress,
        drop_failed=drop_failed, retry_failed=retry_failed, verify=verify, plots=plots)
    if not hasattr(module, "sweep_setups"):  # campaigns of their own shape (spread, repose)
        if json_out or not hasattr(module, "print_summary"):
            emit_json(summary)
        else:
            module.print_summary(summary, typer.echo)
        failed_matter = getattr(module, "FAILED_RUNS_ARE_ERRORS", True)
        if (failed_matter and summary.get("runs", {}).get("failed")) or summary.get("status") != "ok":
            raise typer.Exit(1)
        return
    if json_out:
        emit_json(summary)
    else:
        _print_sweep_summary(summary, out_dir)
    if summary["runs"]["failed"] or summary["status"] != "ok":
        raise typer.Exit(1)


def _print_sweep_summary(summary: dict, out_dir: Path) -> None:
    typer.echo(f"{summary['test']}: {summary['runs']['total']} simulations "
               f"({summary['runs']['run_now']} run now, {summary['runs']['reused']} reused, "
               f"{summary['runs']['failed']} failed) → {out_dir}")
    for name, entry in summary["setups"].items():
        if "error" in entry:
            typer.echo(f"  {name}: {entry['error']}")
            continue
        line = (f"  {name}: {entry['fit']['equation']} (R² = {entry['fit']['r2']:.4f}); "
                f"measured {entry['measured']:g} → {entry['factor']} = {entry['calibrated']:.4f}")
        if entry["inversion"]["extrapolated"]:
            line += " [extrapolated]"
        ver = entry.get("verification", {})
        if ver.get("status") == "ok":
            line += (f"; verification {ver[entry['response']]:.3f} "
                     f"(error {ver['rel_error_pct']:.2f} %)")
        typer.echo(line)
        if "reference" in entry:
            ref = entry["reference"]
            typer.echo(f"    vs {ref['formula']}: {ref['deviation_pct_min']:+.1f} … "
                       f"{ref['deviation_pct_max']:+.1f} %")
    for warning in summary["warnings"]:
        typer.echo(f"  warning: {warning}", err=True)


@app.command()
@handle_errors
def status(out: Annotated[Path, typer.Argument(help="campaign directory")],
           json_out: JsonOpt = False) -> None:
    """Count finished, failed and unfinished points of a campaign directory."""
    from cotcal.workspace import RESULT_NAME, RUNS_DIR, read_json

    runs = sorted((out / RUNS_DIR).glob("*/")) if (out / RUNS_DIR).exists() else []
    counts = {"ok": 0, "failed": 0, "unfinished": 0}
    failed = []
    for run_dir in runs:
        result_path = run_dir / RESULT_NAME
        if not result_path.exists():
            counts["unfinished"] += 1
            continue
        result = read_json(result_path)
        counts["ok" if result.get("status") == "ok" else "failed"] += 1
        if result.get("status") != "ok":
            failed.append({"run_dir": str(run_dir), "reason": result.get("reason", "")})
    payload = {"out": str(out), **counts, "failed_points": failed}
    if json_out:
        emit_json(payload)
    else:
        typer.echo(f"{out}: {counts['ok']} ok, {counts['failed']} failed, "
                   f"{counts['unfinished']} unfinished")
        for item in failed:
            typer.echo(f"  {item['run_dir']}: {item['reason']}")


@app.command()
@handle_errors
def reproduce(
    case: CaseArg,
    out: Annotated[Path | None, typer.Option(help="campaign directory [default: campaigns/<case>]")] = None,
    jobs: Annotated[int | None, typer.Option(min=1, help="LIGGGHTS runs in parallel [default: cores]")] = None,
    full: Annotated[bool, typer.Option(help="full-scale spread validation (hours) instead of the quick one")] = False,
    stage: Annotated[list[str] | None, typer.Option(help="run only these stages (repeatable)")] = None,
    set_: SetOpt = None,
    liggghts: LiggghtsOpt = None,
    executor: Annotated[str, typer.Option(help="where points run: local | dask")] = "local",
    scheduler: Annotated[str | None, typer.Option(help="Dask scheduler address")] = None,
    progress: Annotated[bool, typer.Option(help="progress bars on stderr")] = True,
) -> None:
    """Reproduce the paper end to end: drop → incline → roll → repose → spread, then the report.

    Each stage feeds its calibrated values to the next; rerunning continues where it stopped.
    Writes OUT/<stage>/..., OUT/report.html, OUT/report.md and OUT/material-card.json.

    Example: cotcal reproduce cases/cotton.toml --out campaigns/cotton
    """
    from cotcal.config import load_case, resolve_executable
    from cotcal.executors import make_executor
    from cotcal.report import build_report
    from cotcal.reproduce import STAGES
    from cotcal.reproduce import reproduce as run_all
    from cotcal.runner import RunnerSettings

    loaded = load_case(case, set_)
    exe = resolve_executable(liggghts, loaded)
    out_dir = out or Path("campaigns") / loaded.case.name
    unknown = [s for s in stage or [] if s not in STAGES]
    if unknown:
        from cotcal.errors import ConfigError

        raise ConfigError(f"--stage {unknown[0]!r}: expected one of {', '.join(STAGES)}")
    settings = RunnerSettings(executable=exe, timeout_s=loaded.liggghts.timeout_s,
                              mpi_ranks=loaded.liggghts.mpi_ranks)
    timeline = run_all(case, out_dir, settings,
                       make_executor(executor, jobs or os.cpu_count() or 1, scheduler),
                       overrides=set_, stages=tuple(stage or STAGES), progress=progress,
                       quick=not full)
    paths = build_report(loaded, out_dir, _liggghts_version(out_dir))
    for name, item in timeline["stages"].items():
        typer.echo(f"{name:<8} {item['status']}  {item.get('wall_s', '')}")
    typer.echo(f"report: {paths['html']}")


@app.command()
@handle_errors
def report(
    campaign: Annotated[Path, typer.Argument(help="campaign directory written by reproduce/run")],
    case: Annotated[Path, typer.Option(help="the case file of the campaign")] = Path("cases/cotton.toml"),
) -> None:
    """Regenerate report.html, report.md and material-card.json from an existing campaign."""
    from cotcal.config import load_case
    from cotcal.errors import ConfigError
    from cotcal.report import build_report

    if not campaign.is_dir():
        raise ConfigError(f"{campaign}: not a campaign directory")
    paths = build_report(load_case(case), campaign, _liggghts_version(campaign))
    typer.echo(f"report: {paths['html']}\nmaterial card: {paths['card']}")


def _liggghts_version(campaign: Path) -> str:
    """LIGGGHTS' banner line, read from the first finished run's log in the campaign."""
    for log in campaign.glob("*/runs/*/log.liggghts"):
        first = log.read_text(errors="replace").splitlines()[:1]
        if first and first[0].startswith("LIGGGHTS"):
            return first[0].strip()
    return ""


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
