"""`cotcal plan` and `cotcal run`: what a virtual test's campaign costs, and running it."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from cotcal.cli.common import CaseArg, JsonOpt, LiggghtsOpt, SetOpt, UseOpt, emit_json, handle_errors, runner_settings


@handle_errors
def plan(case: CaseArg,
         test: Annotated[str, typer.Argument(help="virtual test: drop | incline | roll | repose | "
                                                  "spread, or one of the case's [tests.custom.<name>]; "
                                                  "or calibration.NAME, a [calibration.NAME] the case declares")],
         set_: SetOpt = None, json_out: JsonOpt = False,
         strategy: Annotated[str, typer.Option(
             help="repose only: paper | sequential (`cotcal calibrate repose --strategy`)")] = "paper",
         noise_sd: Annotated[float | None, typer.Option(
             min=0.0, help="--strategy sequential: the single-run sd of the angle, ° [default: the "
                           "campaign's own summary.json if there is one]")] = None,
         max_runs: Annotated[int | None, typer.Option(
             min=8, help="--strategy sequential: run budget [default: the case's sequential_max_runs]")] = None,
         ) -> None:
    """Show what `cotcal run TEST CASE` will cost: runs, atoms, time step, steps, wall time, disk.

    A case-defined test ([tests.custom.<name>]) shows what `cotcal simulate` will run: its
    replicates and time step; wall time and disk when the section gives expected_particles and
    simulated_time (else nan).

    calibration.NAME: what `cotcal calibrate case CASE NAME` costs at the most: every test its
    targets name, a run each per evaluation, max_runs evaluations (and what a twin adds).

    Example: cotcal plan cases/cotton.toml drop;
    cotcal plan cases/cotton.toml repose --strategy sequential --noise-sd 14.5;
    cotcal plan cases/examples/sesbania-bench/sesbania-bench.toml calibration.frictions
    """
    from cotcal.campaign import plan_test
    from cotcal.config import load_case
    from cotcal.errors import ConfigError

    declared = test.startswith("calibration.")
    if declared and strategy != "paper":
        raise ConfigError(f"--strategy {strategy!r} for {test}: a declared calibration has one "
                          "strategy, the sequential one; leave --strategy out")
    if strategy not in ("paper", "sequential") or (strategy == "sequential" and test != "repose"):
        raise ConfigError(f"--strategy {strategy!r} for {test}: expected 'paper', or 'sequential' with "
                          "the repose test (the other tests are sweeps)")
    loaded = load_case(case, set_)
    notes: list[str] = []
    terms = None
    if declared:
        from cotcal.calibrate.multi_plan import plan_calibration

        rows, notes = plan_calibration(loaded, test.removeprefix("calibration."))
    elif strategy == "sequential":
        from cotcal.calibrate.sequential_plan import plan_notes, stage_run_counts
        from cotcal.vtests import get_test

        counts, terms = stage_run_counts(loaded, noise_sd=noise_sd, max_runs=max_runs)
        cost = get_test("repose").run_cost(loaded)
        rows = [{"setup": stage, "atoms": cost["atoms"], "runs": runs,
                 **{k: v for k, v in cost.items() if k != "atoms"}} for stage, runs in counts.items()]
        notes = plan_notes(terms)
    else:
        rows = plan_test(test, loaded)
    jobs = os.cpu_count() or 1
    total_runs = sum(r["runs"] for r in rows)
    total_cpu = sum(r["runs"] * r["est_wall_s_per_run"] for r in rows)
    # runs sharing the cores run slower each (memory bandwidth): the test's measured factor
    wall = sum(r["runs"] * r["est_wall_s_per_run"] * (r.get("parallel_slowdown", 1.0)
                                                      if jobs > 1 else 1.0) for r in rows) / jobs
    payload = {"test": test, "case": str(case), "setups": rows, "total_runs": total_runs,
               "est_cpu_s": total_cpu, "est_wall_s": wall, "jobs": jobs,
               "est_disk_mb": sum(r["runs"] * r["disk_mb_per_run"] for r in rows)}
    if terms is not None:
        payload.update({"strategy": strategy, "verification": terms})
    if notes:
        payload["notes"] = notes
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
    # every row's quantities (a calibration's tests have different ones), blank where a row has none
    for key in dict.fromkeys(k for row in rows for k in row):
        if key == "setup":
            continue
        table.add_row(key.replace("_", " "),
                      *[f"{r[key]:.4g}" if isinstance(r.get(key), float) else str(r.get(key, ""))
                        for r in rows])
    console = Console()
    console.print(table)
    console.print(f"{total_runs} runs, ≈ {total_cpu:.0f} CPU-s, ≈ {wall:.0f} s wall "
                  f"({wall / 3600:.2f} h) on {jobs} cores, ≈ {payload['est_disk_mb']:.1f} MB on disk")
    for note in notes:
        console.print(note, markup=False, highlight=False)  # "[calibration.x]" is no markup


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
    progress: Annotated[bool, typer.Option(help="progress on stderr (a bar on a terminal, else lines)")] = True,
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
    from cotcal.campaign import run_test_campaign, summary_printer
    from cotcal.config import calibrated_overrides, load_case
    from cotcal.errors import ConfigError
    from cotcal.executors import make_executor
    from cotcal.vtests import custom_name, get_test

    loaded = load_case(case, calibrated_overrides(use) + list(set_ or []))
    module = get_test(test, loaded)
    if custom_name(test, loaded) is not None:  # before LIGGGHTS is looked up
        raise ConfigError(f"{test} is a case-defined test: it has no calibration campaign of its "
                          f"own; run it with `cotcal simulate {test} {case}`, or calibrate against "
                          f"its responses with a [calibration.<name>] section and `cotcal calibrate "
                          f"case {case}` (see `cotcal calibrate case --help`)")
    settings = runner_settings(loaded, liggghts, timeout)
    out_dir = out or Path("campaigns") / loaded.case.name / test
    summary = run_test_campaign(
        test, loaded, out_dir, settings,
        make_executor(executor, jobs or os.cpu_count() or 1, scheduler), progress=progress,
        drop_failed=drop_failed, retry_failed=retry_failed, verify=verify, plots=plots)
    if not hasattr(module, "sweep_setups"):  # campaigns of their own shape (spread, repose)
        printer = summary_printer(test)
        if json_out or printer is None:
            emit_json(summary)
        else:
            printer(summary, typer.echo)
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
