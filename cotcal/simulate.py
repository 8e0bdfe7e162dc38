"""Forward runs of a virtual test at given parameters (``cotcal simulate``): no fit, no inversion.

A *simulation* runs a virtual test at the case's pair values (after ``--set`` / ``--use``) and
reports each run's responses with their mean, sd and 95 % t confidence interval. It keeps the
output contract of every campaign: ``OUT/runs/<hash>/`` (resumable point store),
``OUT/results.csv`` and ``OUT/summary.json``.

- ``repose``: ``replicates`` insertion seeds at the particle–particle values of
  ``case.pair(material, material)``. The seeds come from their own block (:data:`SEED_OFFSET`,
  :data:`SEED_STRIDE` per ``--seed``), disjoint from every calibration strategy's, so a
  simulated "truth" never shares a heap with the calibration that tries to recover it.
- ``drop`` / ``incline`` / ``roll``: one run per setup at the case's value of the setup's factor
  (``pairs.<specimen>-<plate>.<factor>``). These decks draw no random numbers: a replicate would
  be the same run (same hash), so one run per setup is made and its sd is 0.
- a case-defined test (``[tests.custom.<name>]``, :mod:`cotcal.vtests.custom`): ``replicates``
  seed sets from the same block as repose (or one run when ``seeds_per_run = 0``), responses
  keyed by the section's response names.
- ``spread`` is a multi-condition validation with its own campaign (``cotcal run spread``).

Failed runs are kept (results.csv, ``runs``), counted, and left out of the statistics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cotcal import __version__
from cotcal.calibrate.verification import confidence_interval
from cotcal.config import Case, case_hash, case_path
from cotcal.errors import ConfigError
from cotcal.pipeline import Executor, run_points
from cotcal.runner import RunnerSettings
from cotcal.seeds import FIRST_SEED_PRIME, MAX_SEED, WINDOW_PER_SEED
from cotcal.workspace import CampaignLock, PointSpec, write_json_atomic

#: Replicate numbers (seed indices) of ``cotcal simulate`` (and of a twin experiment's truth)
#: start here, :data:`SEED_STRIDE` per ``--seed`` 0–9: 1 500 000 … 1 599 999. The paper strategy
#: stays below 1 000 000 (``context.SEED_STRIDE`` 100 000 × seeds 0–9) and the sequential one in
#: 1 000 000 … 1 499 999 (``sequential.SEED_OFFSET`` + 50 000 × seeds 0–9). Not higher: a repose
#: replicate r takes the seed window 10007 + r·65·(2·classes + particles), which for the cotton
#: case (20 seeds a run) must end below 2^31, i.e. r < 1 651 902.
SEED_OFFSET = 1_500_000
SEED_STRIDE = 10_000
N_SEEDS = 10
CONFIDENCE = 0.95
DETERMINISTIC = ("drop", "incline", "roll")
SIMULATED = ("repose", *DETERMINISTIC)


@dataclass
class Group:
    """Runs summarised together: one repose parameter set, or one setup of a sweep test.

    ``name`` prefixes the response keys (``"<setup>.rebound_height_mm"``); None for repose.
    """

    name: str | None
    responses: tuple[str, ...]
    specs: list[PointSpec]

    def key(self, response: str) -> str:
        return response if self.name is None else f"{self.name}.{response}"


@dataclass
class Plan:
    test: str
    parameters: dict[str, float]
    groups: list[Group]
    deterministic: bool
    notes: list[str] = field(default_factory=list)


def seed_base(seed: int) -> int:
    """First replicate number of simulation seed block ``seed`` (0–9)."""
    if not 0 <= seed < N_SEEDS:
        raise ConfigError(f"--seed {seed}: expected 0 … {N_SEEDS - 1} (each is a block of "
                          f"{SEED_STRIDE} insertion seeds from {SEED_OFFSET})")
    return SEED_OFFSET + seed * SEED_STRIDE


def max_replicate(seeds_per_run: int) -> int:
    """Largest replicate number whose seed window (:func:`cotcal.seeds.seed_block`) stays below 2^31."""
    return (MAX_SEED + 1 - FIRST_SEED_PRIME) // (WINDOW_PER_SEED * seeds_per_run) - 1


def plan_simulation(test: str, case: Case, replicates: int, seed: int = 0) -> Plan:
    """The points of a simulation of ``test`` at the case's parameters."""
    if replicates < 1:
        raise ConfigError(f"--replicates {replicates}: expected at least 1")
    if test == "spread":
        raise ConfigError("cotcal simulate does not run spread: it is a multi-condition validation "
                          "with its own campaign; use `cotcal run spread CASE`")
    from cotcal.vtests import custom_name

    own = custom_name(test, case)
    if own is not None:
        return _plan_custom(own, case, replicates, seed)
    if test not in SIMULATED:
        mine = ", ".join(case.tests.custom)
        raise ConfigError(f"unknown virtual test {test!r}; cotcal simulate runs "
                          f"{', '.join(SIMULATED)} (spread: `cotcal run spread`)"
                          + (f" and this case's own: {mine}" if mine else ""))
    if test == "repose":
        return _plan_repose(case, replicates, seed)
    return _plan_sweep_test(test, case, replicates)


def _plan_repose(case: Case, replicates: int, seed: int) -> Plan:
    from cotcal.vtests import repose

    if replicates > SEED_STRIDE:
        raise ConfigError(f"--replicates {replicates}: at most {SEED_STRIDE} (one seed block)")
    test = repose.test_config(case)
    pair = case.pair(test.material, test.material)
    params = {f: float(getattr(pair, f)) for f in repose.FACTORS}
    warnings = repose.check_cohesion(case, [params["cohesion_energy_density"]], test,
                                     f"pairs.{test.material}-{test.material}.cohesion_energy_density")
    counts = [c for c in repose.size_counts(case, test) if c.count]
    first = seed_base(seed)
    last = first + replicates - 1
    limit = max_replicate(repose.seeds_per_run(len(counts), sum(c.count for c in counts),
                                               poured_at_once=test.pour_interval == 0))
    if last > limit:
        raise ConfigError(f"{case.case.name}: replicate {last} would need LIGGGHTS seeds past 2^31 "
                          f"for a {sum(c.count for c in counts)}-sphere repose deck (limit: "
                          f"replicate {limit}); use fewer replicates or a lower --seed")
    specs = [repose.make_point(case, params, phase="simulate", replicate=first + i,
                               labels={"point": "simulate"}) for i in range(replicates)]
    prefix = f"{test.material}-{test.material}"
    return Plan("repose", {f"{prefix}.{f}": v for f, v in params.items()},
                [Group(None, tuple(repose.RESPONSES), specs)], deterministic=False,
                notes=warnings)


def _plan_custom(name: str, case: Case, replicates: int, seed: int) -> Plan:
    """A case-defined test: ``replicates`` seed sets, or one run if its deck draws no random
    numbers (``seeds_per_run = 0``)."""
    from cotcal.vtests import custom

    test = custom.section(case, name)
    deterministic = test.seeds_per_run == 0
    notes = []
    if deterministic:
        if replicates > 1:
            notes.append(f"{name} draws no random numbers (seeds_per_run = 0): {replicates} "
                         "replicates would be identical runs; one run was made (sd 0)")
        specs = [custom.make_point(case, name, phase="simulate", labels={"point": "simulate"})]
    else:
        if replicates > SEED_STRIDE:
            raise ConfigError(f"--replicates {replicates}: at most {SEED_STRIDE} (one seed block)")
        first = seed_base(seed)
        if first + replicates - 1 > max_replicate(test.seeds_per_run):
            raise ConfigError(f"{case_path(case)}: tests.custom.{name}.seeds_per_run = "
                              f"{test.seeds_per_run} is too many for replicate "
                              f"{first + replicates - 1} (seeds pass 2^31); use fewer")
        specs = [custom.make_point(case, name, phase="simulate", replicate=first + i,
                                   labels={"point": "simulate"}) for i in range(replicates)]
    return Plan(custom.PREFIX + name, custom.parameters(case, name),
                [Group(None, tuple(test.responses), specs)], deterministic=deterministic,
                notes=notes)


def _plan_sweep_test(test: str, case: Case, replicates: int) -> Plan:
    from cotcal.vtests import get_test

    module = get_test(test)
    parameters, groups = {}, []
    for setup in module.sweep_setups(case):
        value = float(getattr(case.pair(*setup.pair.split("-", 1)), setup.factor))
        parameters[f"{setup.pair}.{setup.factor}"] = value
        groups.append(Group(setup.name, (setup.response,), [setup.make_point(value, "simulate")]))
    notes = []
    if replicates > 1:
        notes.append(f"{test} draws no random numbers: {replicates} replicates would be {replicates} "
                     "identical runs; one run per setup was made (sd 0)")
    return Plan(test, parameters, groups, deterministic=True, notes=notes)


def response_stats(values, deterministic: bool = False, confidence: float = CONFIDENCE) -> dict:
    """n, mean, sd (ddof 1) and the two-sided t interval of the finite ``values``.

    ``values``: (n,) float. A deterministic test's single run is exact: sd 0, interval [mean, mean].
    Fewer than 2 values of a stochastic test: sd and interval NaN.
    """
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    mean = float(v.mean()) if n else math.nan
    if deterministic and n:
        sd, ci = 0.0, [mean, mean]
    elif n >= 2:
        sd, ci = float(v.std(ddof=1)), list(confidence_interval(v, confidence))
    else:
        sd, ci = math.nan, [math.nan, math.nan]
    return {"n": n, "mean": mean, "sd": sd, "ci95": ci}


def run_simulation(test: str, case: Case, out: Path, settings: RunnerSettings, *,
                   executor: Executor, replicates: int = 1, seed: int = 0,
                   progress: bool = True, retry_failed: bool = False) -> dict:
    """Run (or read back) the simulation's points in ``out``; returns the summary it writes."""
    from cotcal.campaign import results_frame

    plan = plan_simulation(test, case, replicates, seed)
    test = plan.test  # a case-defined test by its full name, custom.<name>
    out = Path(out)
    specs = [s for g in plan.groups for s in g.specs]
    with CampaignLock(out):
        batch = run_points(specs, out, settings, executor=executor, progress=progress,
                           retry_failed=retry_failed, description=f"{test}/simulate")
        by_id = {r["point_id"]: r for r in batch.results}
        runs, responses = [], {}
        for group in plan.groups:
            results = [by_id.get(s.point_id, {"point_id": s.point_id, "labels": s.labels,
                                               "status": "failed", "reason": "not run"})
                       for s in group.specs]
            ok = [r for r in results if r.get("status") == "ok"]
            for response in group.responses:
                values = [r["responses"].get(response, math.nan) for r in ok]
                responses[group.key(response)] = response_stats(values, plan.deterministic)
            runs += [_run_row(r, group.name) for r in results]
        failed = sum(1 for r in runs if r["status"] != "ok")
        results_frame([by_id[s.point_id] for s in specs if s.point_id in by_id]).to_csv(
            out / "results.csv", index=False)
        summary = {
            "test": test, "case": case_path(case), "case_name": case.case.name,
            "case_hash": case_hash(case), "cotcal_version": __version__, "out_dir": str(out),
            "status": "ok" if not failed else ("all_failed" if failed == len(runs) else "some_failed"),
            "parameters": plan.parameters, "deterministic": plan.deterministic,
            "replicates": 1 if plan.deterministic else replicates,
            "seed": None if plan.deterministic else seed,
            "seed_indices": None if plan.deterministic else
            [seed_base(seed), seed_base(seed) + replicates - 1],
            "confidence": CONFIDENCE, "responses": responses,
            "run_counts": {"total": len(runs), "run_now": batch.n_run, "reused": batch.n_cached,
                           "failed": failed},
            "notes": plan.notes, "runs": runs,
        }
        write_json_atomic(out / "summary.json", summary)
    return summary


def _run_row(result: dict, setup: str | None) -> dict:
    labels = result.get("labels", {})
    row = {"point_id": result["point_id"], "run_dir": f"runs/{result['point_id']}"}
    if setup is not None:
        row["setup"] = setup
    row.update({"replicate": labels.get("replicate"), "seed": labels.get("seed"),
                "status": result.get("status", "failed"), "reason": result.get("reason", ""),
                "wall_s": result.get("wall_s"), "cached": bool(result.get("cached")),
                "responses": result.get("responses", {})})
    return row


def print_summary(summary: dict, echo) -> None:
    """Lines for people: parameters, one line per response, failures, notes."""
    counts = summary["run_counts"]
    echo(f"{summary['test']} simulation: {counts['total']} runs ({counts['run_now']} run now, "
         f"{counts['reused']} reused, {counts['failed']} failed) → {summary['out_dir']}")
    echo("  parameters: " + ", ".join(f"{k} = {v:g}" for k, v in summary["parameters"].items()))
    for key, s in summary["responses"].items():
        lo, hi = s["ci95"]
        interval = f"95 % CI {lo:.4g} … {hi:.4g}" if math.isfinite(lo) else "95 % CI n/a"
        echo(f"  {key}: mean {s['mean']:.4g}, sd {s['sd']:.3g}, {interval} (n = {s['n']})")
    for run in summary["runs"]:
        if run["status"] != "ok":
            echo(f"  failed: {run['run_dir']}: {run['reason']}")
    for note in summary["notes"]:
        echo(f"  note: {note}")
