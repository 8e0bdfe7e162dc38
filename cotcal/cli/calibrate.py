"""`cotcal calibrate ...`: staged multi-factor calibrations (the repose workflow of paper 2.5)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from cotcal.cli.common import emit_json, handle_errors, runner_settings

app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                  help="Staged calibrations: screening → steepest ascent → Box–Behnken → "
                       "RSM fit → verification.")


@app.command("repose")
@handle_errors
def repose(
    case: Annotated[Path, typer.Argument(help="case file, e.g. cases/cotton.toml",
                                         show_default=False)],
    out: Annotated[Path | None, typer.Option(
        help="campaign directory [default: campaigns/<case>/repose]")] = None,
    stage: Annotated[str, typer.Option(
        help="screen | ascent | bbd | fit | verify | all (each stage needs the ones before)")
    ] = "all",
    jobs: Annotated[int | None, typer.Option(
        min=1, help="LIGGGHTS runs in parallel [default: cores]")] = None,
    replicates: Annotated[int | None, typer.Option(
        min=1, help="runs (insertion seeds) per design point [default: the case's "
                    "tests.repose.replicates; sequential: tests.repose.sequential_replicates]")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="override a case key: --set tests.repose.max_time=5 (repeatable)")] = None,
    use: Annotated[list[Path] | None, typer.Option(
        "--use", help="take calibrated particle–wall values from earlier campaigns' "
                      "summary.json (or their directories), repeatable")] = None,
    liggghts: Annotated[str | None, typer.Option(
        "--liggghts", help="LIGGGHTS executable (else $COTCAL_LIGGGHTS, PATH)")] = None,
    timeout: Annotated[float | None, typer.Option(help="per-run timeout, s")] = None,
    retry_failed: Annotated[bool, typer.Option(help="re-run points recorded as failed")] = False,
    progress: Annotated[bool, typer.Option(help="progress on stderr (a bar on a terminal, else lines)")] = True,
    plots: Annotated[bool, typer.Option(help="--strategy paper: write the stages' PNG plots")] = True,
    strategy: Annotated[str, typer.Option(
        help="paper: the paper's staged protocol (screen, ascent, Box–Behnken, fit, verify); "
             "sequential: space-filling start + Gaussian-process surrogate batches + a sequential "
             "verification that stops when its confidence interval is inside (or outside) the "
             "tolerance (≤ --max-runs runs)")] = "paper",
    max_runs: Annotated[int | None, typer.Option(
        min=8, help="run budget of --strategy sequential [default: the case's "
                    "tests.repose.sequential_max_runs] (a ±2 % confirmation needs at least "
                    "(1.96·sd / (0.02·target))² runs at one point: ~900 at a 15° replicate "
                    "scatter and a 47° target, ~4 at 1°)")] = None,
    tolerance: Annotated[float, typer.Option(
        help="--strategy sequential: accepted relative error of the verified mean, %")] = 2.0,
    seed: Annotated[int, typer.Option(
        min=0, max=9, help="campaign seed 0–9: an independent set of insertion seeds (and, for "
                           "--strategy sequential, of start design), to repeat a campaign")] = 0,
    json_out: Annotated[bool, typer.Option(
        "--json", help="print the machine-readable summary to stdout")] = False,
) -> None:
    """Calibrate particle–particle restitution, rolling and static friction and SJKR cohesion
    against the measured angle of repose (paper section 2.5, Tables 6–11).

    --strategy paper (default) writes OUT/<stage>/{runs.csv, points.csv, *.png, summary.json};
    --strategy sequential writes OUT/{runs.csv, sequential.png} (default OUT:
    campaigns/<case>/repose-sequential). Both write OUT/summary.json and OUT/material-card.json;
    simulations are stored in OUT/runs/<hash>/ and reused on every rerun (interrupt any time).
    The single-run scatter of the angle can be large (~15° sd for a 12-sphere heap), so both
    strategies size their verification from the measured scatter; `cotcal report` shows either.

    Exit status: 0 calibrated and verified; 1 verification outside the tolerance (status
    not_verified), target unreachable inside the admissible ranges, not confirmed within the
    budget (the summary says why, with the evidence) or an incomplete campaign.

    Examples: cotcal calibrate repose cases/cotton.toml --jobs 2 (≈ 6 min, ~4200 runs)
              cotcal calibrate repose cases/cotton.toml --strategy sequential (≈ 2–4 min)
    """
    from cotcal.calibrate.paper import run_calibration
    from cotcal.config import calibrated_overrides, load_case
    from cotcal.errors import ConfigError
    from cotcal.pipeline import LocalExecutor

    if strategy not in ("paper", "sequential"):
        raise ConfigError(f"--strategy {strategy!r}: expected 'paper' or 'sequential'")
    loaded = load_case(case, calibrated_overrides(use) + list(set_ or []))
    settings = runner_settings(loaded, liggghts, timeout)
    default_name = "repose" if strategy == "paper" else "repose-sequential"
    out_dir = out or Path("campaigns") / loaded.case.name / default_name
    if strategy == "sequential":
        from cotcal.calibrate.sequential import print_summary as print_sequential
        from cotcal.calibrate.sequential import run_sequential_repose

        summary = run_sequential_repose(
            loaded, out_dir, settings, executor=LocalExecutor(jobs or os.cpu_count() or 1),
            progress=progress, seed=seed, max_runs=max_runs, tolerance_pct=tolerance,
            **({"replicates": replicates} if replicates else {}))
        if json_out:
            emit_json(summary)
        else:
            print_sequential(summary, typer.echo)
        if summary["status"] != "verified":
            raise typer.Exit(1)
        return
    summary = run_calibration(loaded, out_dir, settings,
                              executor=LocalExecutor(jobs or os.cpu_count() or 1), stage=stage,
                              progress=progress, replicates=replicates,
                              retry_failed=retry_failed, seed=seed, plots=plots)
    if json_out:
        emit_json(summary)
    else:
        from cotcal.calibrate.paper import print_summary

        print_summary(summary, typer.echo)
    if summary["status"] != "ok" and not (stage != "all" and summary["status"] == "incomplete"):
        raise typer.Exit(1)


from cotcal.cli.calibrate_case import calibrate_case  # noqa: E402 - registered beside repose

app.command("case")(calibrate_case)
