"""`cotcal coverage`: do the sequential strategy's 90 % credible ranges contain the truth 90 % of the time?"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from cotcal.cli.common import JsonOpt, LiggghtsOpt, SetOpt, emit_json, handle_errors, runner_settings


@handle_errors
def coverage(
    twins: Annotated[int | None, typer.Option(
        min=1, help="twin experiments, split evenly over the surfaces [default: 200 (fast tier), "
                    "8 (--smoke), 10 (--real)]")] = None,
    real: Annotated[Path | None, typer.Option(
        "--real", help="the real tier: LIGGGHTS twins (`cotcal twin repose`) of this case file at "
                       "truths drawn from its factor box; resumable")] = None,
    truth_seed: Annotated[int, typer.Option(
        min=0, help="--real: numpy seed of the truths (the README's tiers: 2317 cotton, 2318 "
                    "sesbania)")] = 0,
    cohesion_max: Annotated[float | None, typer.Option(
        help="--real: draw k below this, J/m³ (e.g. cotton's sinking ceiling, 1150) [default: the "
             "box's top]")] = None,
    jobs: Annotated[int, typer.Option(min=1, help="--real: LIGGGHTS runs in parallel")] = 1,
    set_: SetOpt = None,
    liggghts: LiggghtsOpt = None,
    smoke: Annotated[bool, typer.Option(
        "--smoke", help="the small tier of `make test`: 8 twins, 160-run budgets (seconds)")] = False,
    surface: Annotated[list[str] | None, typer.Option(
        help="ridge | flat | cliff | bimodal (repeatable) [default: all four]")] = None,
    seed: Annotated[int, typer.Option(min=0, help="seed of the truths and of every run's scatter")] = 0,
    max_runs: Annotated[int | None, typer.Option(
        min=40, help="run budget of each twin's calibration [default: the tier's]")] = None,
    out: Annotated[Path | None, typer.Option(
        help="directory for coverage.json and rank_histogram.png (--real: coverage-real.json, .csv, "
             ".md and twin<i>/) [default: campaigns/coverage, campaigns/<case>/coverage-real-s<seed>]")
                   ] = None,
    progress: Annotated[bool, typer.Option(help="one line per twin on stderr")] = True,
    json_out: JsonOpt = False,
) -> None:
    """Coverage of the sequential strategy's credible ranges, measured on synthetic twins.

    A reported range is worth quoting only if it contains the true value at its stated rate. Each
    twin draws a truth uniformly from the cotton repose box (restitution, rolling and static
    friction, cohesion), simulates its target like `cotcal twin repose` (a mean of runs with a
    95 % half-width at most the tolerance), runs the real sequential loop against it and checks,
    per factor, whether the truth lies in the reported 5–95 % range: the 90 % range.

    The runs come from synthetic response surfaces (the "fast tier"), not from LIGGGHTS: they carry
    the measured pathologies: a ridge (one angle, four factors), flat directions, a cliff where
    cohesive heaps sink (failed runs), bimodal scatter (no pile = 0°, or a heap). They measure
    the statistics of the strategy, never a material. The real tier is `cotcal twin repose`.

    Output: per factor the share of truths inside with its 95 % Clopper–Pearson interval (a twin
    without a range is a miss), per surface; the goal is 84–96 % for every factor, none below 80 %.
    OUT/rank_histogram.png: the truth's rank in its family per factor (simulation-based
    calibration): flat = calibrated, U-shaped = too narrow, a hump = too wide.
    OUT/coverage.json (--json prints it) has every twin. Exit status 0 goal met, 1 not met.

    The real tier (--real CASE): N LIGGGHTS twins, twin i at the i-th truth drawn uniformly from
    the case's free factors (numpy seed --truth-seed, 4 decimals) with campaign seed i % 10, one
    at a time. OUT/twin<i>.json marks twin i done (a rerun skips it after checking its truth;
    --twins can grow). OUT/coverage-real.json/.csv/.md: per twin truth, verdict, status, per
    factor range / identified / holds, runs and wall/CPU time; per factor the share of truths
    inside with its Clopper–Pearson interval (a refused twin, no usable target, is left out).
    Exit status 0 every range holds its truth, 1 otherwise.

    \b
    Example: cotcal coverage --twins 40 --out /tmp/coverage
             cotcal coverage --real cases/sesbania.toml --twins 10 --truth-seed 2318
    """
    if real is not None:
        return _real_tier(real, twins or 10, truth_seed, cohesion_max, jobs, list(set_ or []),
                          liggghts, max_runs, out, progress, json_out)
    from cotcal.calibrate.coverage import FAST, SMOKE, SURFACES, run_coverage
    from cotcal.errors import ConfigError

    surfaces = tuple(surface or SURFACES)
    unknown = [s for s in surfaces if s not in SURFACES]
    if unknown:
        raise ConfigError(f"--surface {', '.join(unknown)}: expected one of {', '.join(SURFACES)}")
    if twins is not None and twins < 4:
        raise ConfigError(f"--twins {twins}: the fast tier needs at least 4 (one per surface)")
    out = out or Path("campaigns/coverage")
    tier = SMOKE if smoke else FAST
    tier = replace(tier, seed=seed, **({"n_twins": twins} if twins else {}),
                   **({"max_runs": max_runs} if max_runs else {}))

    def report(twin: dict) -> None:
        inside = " ".join(f"{f[:4]}={'in' if r['inside'] else 'OUT'}" for f, r in twin["factors"].items())
        typer.echo(f"[coverage] {twin['surface']} #{twin['index']}: {twin['status']} after "
                   f"{twin['runs']} runs; {inside}", err=True)

    result = run_coverage(tier, surfaces, out, progress=report if progress else None)
    if json_out:
        emit_json({k: v for k, v in result.items() if k != "twins"} | {"out_dir": str(out)})
    else:
        print_table(result, typer.echo)
        typer.echo(f"  → {out}/coverage.json, {out}/rank_histogram.png")
    if not result["goal_met"]:
        raise typer.Exit(1)


def print_table(result: dict, echo) -> None:
    goal = result["goal"]
    echo(f"coverage of the {result['level']:.0%} credible ranges ({result['range']}) over "
         f"{result['n_twins']} synthetic twins ({', '.join(result['surfaces'])}); goal "
         f"{goal['low']:.0%}–{goal['high']:.0%}, none below {goal['floor']:.0%}")
    echo(f"  {'factor':<26}{'inside':>10}{'coverage':>10}  95 % CI        identified  by surface")
    for f, row in result["coverage"].items():
        lo, hi = row["ci95"]
        by = ", ".join(f"{s} {r['coverage']:.0%}" for s, r in row["by_surface"].items())
        echo(f"  {f:<26}{row['inside']:>5}/{row['n']:<4}{row['coverage']:>10.1%}  {lo:.1%}–{hi:.1%}"
             f"   {row['identified']:>5}       {by}")
    echo(f"  calibrations: {result['statuses']}; {result['cpu_s']} CPU-s, {result['wall_s']} s wall; "
         f"goal {'met' if result['goal_met'] else 'NOT met'}")


def _real_tier(case: Path, twins: int, truth_seed: int, cohesion_max: float | None, jobs: int,
               overrides: list[str], liggghts: str | None, max_runs: int | None, out: Path | None,
               progress: bool, json_out: bool) -> None:
    from cotcal.calibrate.coverage_real import run_real_coverage
    from cotcal.config import load_case
    from cotcal.pipeline import LocalExecutor

    loaded = load_case(case, overrides)
    settings = runner_settings(loaded, liggghts)
    out = out or Path("campaigns") / loaded.case.name / f"coverage-real-s{truth_seed}"

    def report(row: dict, resumed: bool) -> None:
        holds = row["refused"] or " ".join(f"{f[:4]}={'in' if r['inside'] else 'OUT'}"
                                           for f, r in row["factors"].items())
        typer.echo(f"[coverage --real] twin {row['index']}{' (done before)' if resumed else ''}: "
                   f"{row['verdict']}, {row['status']} after {row['calibration_runs']} runs, "
                   f"{row['wall_s']} s; {holds}", err=True)

    result = run_real_coverage(case, overrides, twins, truth_seed, out, settings, LocalExecutor(jobs),
                               cohesion_max=cohesion_max, max_runs=max_runs,
                               progress=report if progress else None)
    if json_out:
        emit_json({k: v for k, v in result.items() if k != "twins"} | {"out_dir": str(out)})
    else:
        typer.echo((out / "coverage-real.md").read_text())
        typer.echo(f"  → {out}/coverage-real.json, .csv, .md")
    if any(c["inside"] < c["n"] for c in result["coverage"].values()):
        raise typer.Exit(1)
