"""`cotcal calibrate case CASE [NAME]`: a calibration the case file declares, over any case keys and
against several responses (:mod:`cotcal.calibrate.multi`)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from cotcal.cli.common import CaseArg, JsonOpt, LiggghtsOpt, SetOpt, UseOpt, emit_json, handle_errors, runner_settings


@handle_errors
def calibrate_case(
    case: CaseArg,
    name: Annotated[str | None, typer.Argument(
        help="the [calibration.NAME] to run [default: the case's only one]", show_default=False)] = None,
    out: Annotated[Path | None, typer.Option(help="campaign directory [default: campaigns/<case>/<NAME>]")] = None,
    jobs: Annotated[int | None, typer.Option(min=1, help="LIGGGHTS runs in parallel [default: cores]")] = None,
    max_runs: Annotated[int | None, typer.Option(
        min=8, help="budget in evaluations (one run of every target's test each) [default: the "
                    "section's max_runs]")] = None,
    seed: Annotated[int, typer.Option(
        min=0, max=9, help="campaign seed 0–9: an independent start design and set of seeds")] = 0,
    set_: SetOpt = None, use: UseOpt = None, liggghts: LiggghtsOpt = None,
    timeout: Annotated[float | None, typer.Option(help="per-run timeout, s")] = None,
    retry_failed: Annotated[bool, typer.Option(help="re-run points recorded as failed")] = False,
    progress: Annotated[bool, typer.Option(help="progress on stderr")] = True,
    json_out: JsonOpt = False,
) -> None:
    """Run a calibration declared in the case file: any case keys as factors, one or more
    responses of the case's tests as targets, the sequential strategy (one Gaussian-process
    surrogate per target, the family no target rules out, a verification where every target's
    95 % interval must lie inside its tolerance).

    \b
    Write the section in the case file:
      [calibration.frictions]
      description = "seed frictions from two bench tests"
      replicates = 3        # seeds per design point (>= 2)
      max_runs = 150        # evaluations; each runs every target's test once
      [calibration.frictions.factors]     # dotted case key (as --set takes it) = [LOW, HIGH]
      "pairs.seed-seed.static_friction" = [0.2, 0.8]
      "pairs.seed-seed.rolling_friction" = [0.02, 0.30]
      [calibration.frictions.targets.angle]
      test = "lifting_cylinder"   # a [tests.custom.<name>] of the case, or "repose"
      response = "angle_deg"      # one of that test's responses
      value = 24.4                # measured, in the response's unit
      tolerance = 1.0             # accepted |mean - value| (or tolerance_pct = 4)
      source = "bench, 5 lifts"
      [calibration.frictions.targets.density]
      test = "poured_density"
      response = "bulk_density_kg_m3"
      value = 712.0
      tolerance_pct = 1.0
      source = "bench, 3 cups"
    Optional keys: n_initial (start points, default 4 per factor + 2), batch_size (2),
    verify_chunk (6: a verification's first look), max_verify (300), confidence (0.95), and
    value_sd per target (the measured value's standard error).

    Writes OUT/runs.csv (one row per evaluation, every target's value), OUT/summary.json
    (solution, verifications, the consistent family and each target's own, identification per
    factor; `calibrated` applies with --use) and OUT/material-card.json. Runs live in
    OUT/runs/<hash>/ and are reused on a rerun.

    Exit status: 0 verified; 1 not verified (target_unreachable, noise_limited, budget_exhausted:
    the summary says why).

    Example: cotcal calibrate case cases/examples/sesbania-bench/sesbania-bench.toml frictions --jobs 1
    """
    from cotcal.calibrate.multi_case import print_summary, run_case_calibration
    from cotcal.calibrate.targets import calibration_targets
    from cotcal.config import calibrated_overrides, load_case
    from cotcal.pipeline import LocalExecutor

    loaded = load_case(case, calibrated_overrides(use) + list(set_ or []))
    calibration_targets(loaded, name)  # a missing section is a ConfigError before LIGGGHTS is looked up
    settings = runner_settings(loaded, liggghts, timeout)
    summary = run_case_calibration(loaded, name, out, settings,
                                   executor=LocalExecutor(jobs or os.cpu_count() or 1),
                                   progress=progress, seed=seed, max_runs=max_runs,
                                   retry_failed=retry_failed)
    if json_out:
        emit_json(summary)
    else:
        print_summary(summary, typer.echo)
    if summary["status"] != "verified":
        raise typer.Exit(1)
