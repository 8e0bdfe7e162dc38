"""`cotcal simulate`: a forward run of a virtual test at the case's (or overridden) parameters."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from cotcal.cli.common import CaseArg, JsonOpt, LiggghtsOpt, SetOpt, UseOpt, emit_json, handle_errors, runner_settings


@handle_errors
def simulate(
    test: Annotated[str, typer.Argument(help="virtual test: repose | drop | incline | roll, or "
                                             "one of the case's [tests.custom.<name>]",
                                        show_default=False)],
    case: CaseArg,
    replicates: Annotated[int | None, typer.Option(
        min=1, help="repose: runs (insertion seeds) [default: the case's tests.repose.replicates; "
                    "a case-defined test: its replicates]; drop/incline/roll are deterministic: "
                    "one run per setup whatever N")] = None,
    seed: Annotated[int, typer.Option(
        min=0, max=9, help="seed block 0–9 (repose): replicate numbers 1 500 000 + 10 000·SEED …, "
                           "disjoint from every calibration strategy's seeds")] = 0,
    out: Annotated[Path | None, typer.Option(
        help="campaign directory [default: campaigns/<case>/simulate-<test>]")] = None,
    jobs: Annotated[int | None, typer.Option(min=1, help="LIGGGHTS runs in parallel [default: cores]")] = None,
    set_: SetOpt = None,
    use: UseOpt = None,
    liggghts: LiggghtsOpt = None,
    timeout: Annotated[float | None, typer.Option(help="per-run timeout, s")] = None,
    retry_failed: Annotated[bool, typer.Option(help="re-run points recorded as failed")] = False,
    progress: Annotated[bool, typer.Option(help="progress on stderr (a bar on a terminal, else lines)")] = True,
    json_out: JsonOpt = False,
) -> None:
    """Run a virtual test at the case's parameters (no fit): per-run responses, mean, sd, 95 % CI.

    repose runs N insertion seeds at pairs.<material>-<material> (restitution, rolling and static
    friction, SJKR cohesion); drop, incline and roll run once per setup at the pair value of the
    setup's factor (they are deterministic: sd 0). Change any value with --set or take calibrated
    ones with --use. Responses are keyed by result column (repose: repose_angle_deg, …; sweep
    tests: <setup>.<response>, e.g. <setup>.rebound_height_mm). Failed runs are recorded,
    counted and left out of the statistics.

    A case-defined test ([tests.custom.<name>] with its own Jinja template and extractors, see
    the README's "Your own virtual test") runs its replicates, each with its own seeds;
    its responses are keyed by the names in its [tests.custom.<name>.responses].

    Writes OUT/runs/<hash>/ (reused by a rerun), OUT/results.csv and OUT/summary.json
    (--json prints it: test, case, parameters, responses {n, mean, sd, ci95}, runs).
    Exit status: 0 every run ok, 1 some runs failed, 2 bad input.

    \b
    Example: cotcal simulate repose cases/cotton.toml --replicates 100
             --set pairs.<material>-<material>.cohesion_energy_density=700 --jobs 2
    (<material>: the case's tests.repose.material)
             cotcal simulate poured_density
             cases/examples/sesbania-bench/sesbania-bench.toml --jobs 1
    """
    from cotcal.config import calibrated_overrides, load_case
    from cotcal.pipeline import LocalExecutor
    from cotcal.simulate import plan_simulation, print_summary, run_simulation

    loaded = load_case(case, calibrated_overrides(use) + list(set_ or []))
    if replicates is None:
        from cotcal.vtests import custom_name

        own = custom_name(test, loaded)
        replicates = (loaded.section("repose").replicates if test == "repose"
                      else loaded.tests.custom[own].replicates if own is not None else 1)
    plan_simulation(test, loaded, replicates, seed)  # refuse bad input before LIGGGHTS is looked up
    settings = runner_settings(loaded, liggghts, timeout)
    out_dir = out or Path("campaigns") / loaded.case.name / f"simulate-{test}"
    summary = run_simulation(test, loaded, out_dir, settings,
                             executor=LocalExecutor(jobs or os.cpu_count() or 1),
                             replicates=replicates, seed=seed, progress=progress,
                             retry_failed=retry_failed)
    if json_out:
        emit_json(summary)
    else:
        print_summary(summary, typer.echo)
    if summary["run_counts"]["failed"]:
        raise typer.Exit(1)
