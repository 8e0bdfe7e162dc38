"""`cotcal twin ...`: twin experiments — calibrate against a simulated truth and check the recovery."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from cotcal.cli.common import CaseArg, JsonOpt, LiggghtsOpt, SetOpt, UseOpt, emit_json, handle_errors, runner_settings

app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                  help="Twin experiments: simulate a known truth, calibrate against it, check "
                       "whether the calibration recovers it.")


@app.command("repose")
@handle_errors
def repose(
    case: CaseArg,
    truth: Annotated[list[str] | None, typer.Option(
        "--truth", help="a true particle–particle value: --truth "
                        "pairs.<material>-<material>.cohesion_energy_density=700 (repeatable; the other "
                        "factors are the case's pair values)")] = None,
    target_replicates: Annotated[int | None, typer.Option(
        min=2, help="truth runs for the target [default: sized so that the target's 95 % CI "
                    "half-width is at most the tolerance; 12 … 1000 runs]")] = None,
    strategy: Annotated[str, typer.Option(help="sequential (credible ranges) | paper (a point only)")
                        ] = "sequential",
    seed: Annotated[int, typer.Option(
        min=0, max=9, help="seed 0–9: the truth's seed block (simulate's) and the calibration's "
                           "campaign seed; the two never share an insertion seed")] = 0,
    max_runs: Annotated[int | None, typer.Option(
        min=8, help="run budget of the sequential calibration [default: the case's "
                    "tests.repose.sequential_max_runs]")] = None,
    tolerance: Annotated[float, typer.Option(
        help="sequential: accepted relative error of the verified mean, % (paper: the case's)")] = 2.0,
    replicates: Annotated[int | None, typer.Option(
        min=1, help="runs per design point of the calibration [default: the strategy's; "
                    "sequential needs >= 2]")] = None,
    out: Annotated[Path | None, typer.Option(
        help="directory [default: campaigns/<case>/twin-repose-<truth>-s<seed>]")] = None,
    jobs: Annotated[int | None, typer.Option(min=1, help="LIGGGHTS runs in parallel [default: cores]")] = None,
    set_: SetOpt = None,
    use: UseOpt = None,
    liggghts: LiggghtsOpt = None,
    timeout: Annotated[float | None, typer.Option(help="per-run timeout, s")] = None,
    progress: Annotated[bool, typer.Option(help="progress on stderr")] = True,
    json_out: JsonOpt = False,
) -> None:
    """Twin experiment on the repose calibration: can it recover a known truth?

    1. simulates the angle of repose at the truth (OUT/truth/, `cotcal simulate` seeds) and takes
    the mean as the target, with its 95 % CI; 2. calibrates against it (OUT/calibration/, the
    case's factor box); 3. judges every factor: "pass" if the truth lies in the reported 5–95 %
    credible range, "fail" if not, "not identified" if that range covers more than 70 % of the
    factor's box, "inconclusive" if the calibration did not end calibrated (e.g. noise_limited) or
    the truth misses the range by less than the target's own uncertainty. OUT/summary.json
    (--json prints it) has the table: truth, range, inside, identified, verdict.

    Exit status: 0 verdict pass; 1 fail, inconclusive or not identified; 2 bad input (e.g. a truth
    outside the factor box or past the cohesion ceiling).

    \b
    Example: cotcal twin repose cases/cotton.toml --jobs 2
             --truth pairs.<material>-<material>.cohesion_energy_density=1100
    (<material>: the case's tests.repose.material)
    """
    from cotcal.calibrate.twin import check_truth, default_out, print_summary, run_twin
    from cotcal.config import calibrated_overrides
    from cotcal.errors import ConfigError
    from cotcal.pipeline import LocalExecutor

    if strategy == "paper" and max_runs is not None:
        raise ConfigError("--max-runs applies to --strategy sequential (the paper strategy's runs "
                          "follow from its design and replicates)")
    overrides = calibrated_overrides(use) + list(set_ or [])
    loaded, _, given, _, _, _ = check_truth(case, overrides, truth)  # bad input: before LIGGGHTS
    settings = runner_settings(loaded, liggghts, timeout)
    out_dir = out or default_out(loaded.case.name, given, seed, strategy)
    summary = run_twin(case, overrides, truth, out_dir, settings,
                       LocalExecutor(jobs or os.cpu_count() or 1), strategy=strategy, seed=seed,
                       target_replicates=target_replicates, max_runs=max_runs,
                       tolerance_pct=tolerance, replicates=replicates, progress=progress)
    if json_out:
        emit_json(summary)
    else:
        print_summary(summary, typer.echo)
    if summary["verdict"] != "pass":
        raise typer.Exit(1)


@app.command("case")
@handle_errors
def case_twin(
    case: CaseArg,
    name: Annotated[str | None, typer.Argument(
        help="the [calibration.NAME] to test [default: the case's only one]", show_default=False)] = None,
    truth: Annotated[list[str] | None, typer.Option(
        "--truth", help="a true value of one of the calibration's factors: --truth "
                        "pairs.A-B.static_friction=0.4 (repeatable; the others keep the case's value)")] = None,
    target_replicates: Annotated[int | None, typer.Option(
        min=2, help="truth runs for the targets [default: 6]")] = None,
    seed: Annotated[int, typer.Option(
        min=0, max=9, help="seed 0–9: the truth's seed block (simulate's) and the calibration's")] = 0,
    max_runs: Annotated[int | None, typer.Option(
        min=8, help="budget in evaluations [default: the section's max_runs]")] = None,
    out: Annotated[Path | None, typer.Option(help="directory [default: campaigns/<case>/twin-<NAME>-s<seed>]")] = None,
    jobs: Annotated[int | None, typer.Option(min=1, help="LIGGGHTS runs in parallel [default: cores]")] = None,
    set_: SetOpt = None, use: UseOpt = None, liggghts: LiggghtsOpt = None,
    timeout: Annotated[float | None, typer.Option(help="per-run timeout, s")] = None,
    progress: Annotated[bool, typer.Option(help="progress on stderr")] = True,
    json_out: JsonOpt = False,
) -> None:
    """Twin experiment on a calibration the case declares ([calibration.NAME], see `cotcal
    calibrate case --help`): simulate every target's test at a known truth (OUT/runs, simulate's
    seeds), take the means as targets (their standard errors as value_sd), calibrate
    (OUT/calibration/), and judge every factor as `cotcal twin repose` does: pass, fail, not
    identified or inconclusive; beside it, what each response alone would have said.

    Exit status: 0 verdict pass; 1 otherwise; 2 bad input (a truth outside its range).

    Example: cotcal twin case tests/data/calibration/bounce.toml --truth pairs.grain-steel.restitution=0.55
    """
    from cotcal.calibrate.multi_twin import print_summary, run_case_twin
    from cotcal.calibrate.targets import calibration_targets
    from cotcal.config import calibrated_overrides, load_case
    from cotcal.pipeline import LocalExecutor

    loaded = load_case(case, calibrated_overrides(use) + list(set_ or []))
    _, _, space, _ = calibration_targets(loaded, name)
    from cotcal.calibrate.multi_twin import parse_truth

    parse_truth(space, truth, loaded)  # bad input: before LIGGGHTS is looked up
    settings = runner_settings(loaded, liggghts, timeout)
    summary = run_case_twin(loaded, name, truth, out, settings,
                            executor=LocalExecutor(jobs or os.cpu_count() or 1),
                            replicates=target_replicates, seed=seed, max_runs=max_runs, progress=progress)
    if json_out:
        emit_json(summary)
    else:
        print_summary(summary, typer.echo)
    if summary["verdict"] != "pass":
        raise typer.Exit(1)
