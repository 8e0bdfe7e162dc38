"""Sweep → quadratic fit → inversion of the measured value → verification run.

The shape shared by the drop, incline and roll tests (paper section 2.4): each *setup* sweeps one
pair property, LIGGGHTS gives the response at each value, a quadratic links the two, the measured
response is inverted to the calibrated value, and one more LIGGGHTS run at that value checks it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from cotcal import __version__
from cotcal.errors import ConfigError
from cotcal.pipeline import BatchOutcome, Executor, run_points
from cotcal.runner import RunnerSettings
from cotcal.vtests.sweep import SweepSetup
from cotcal.workspace import CampaignLock, PointSpec, write_json_atomic


def results_frame(outcomes: list[dict]):
    """Rows of results.csv: labels, responses, status, wall_s, run_dir, reason."""
    import pandas as pd

    rows = []
    for result in outcomes:
        row = dict(result.get("labels", {}))
        row.update(result.get("responses", {}))
        row["status"] = result.get("status", "failed")
        row["wall_s"] = result.get("wall_s", math.nan)
        row["run_dir"] = f"runs/{result['point_id']}"
        row["reason"] = result.get("reason", "")
        rows.append(row)
    return pd.DataFrame(rows)


def run_sweep_campaign(
    test: str,
    setups: list[SweepSetup],
    out_dir: Path,
    settings: RunnerSettings,
    *,
    executor: Executor,
    progress: bool = True,
    drop_failed: bool = False,
    retry_failed: bool = False,
    verify: bool = True,
    plots: bool = True,
    context: dict[str, Any] | None = None,
) -> dict:
    """Run every setup's sweep (all points in one parallel batch), fit, invert, verify."""
    from cotcal.stats.curve import fit_polynomial, invert_curve

    out_dir = Path(out_dir)
    summary: dict[str, Any] = {
        "test": test, "cotcal_version": __version__, **(context or {}),
        "setups": {}, "calibrated": {}, "warnings": [],
    }
    with CampaignLock(out_dir):
        _prewarm_imports(plots)
        sweep_specs = [spec for setup in setups for spec in setup.sweep]
        batch = run_points(sweep_specs, out_dir, settings, executor=executor,
                           progress=progress, retry_failed=retry_failed,
                           description=f"{test}/sweep")
        by_id = {r["point_id"]: r for r in batch.results}
        all_results = list(batch.results)
        verify_specs: list[tuple[SweepSetup, PointSpec]] = []
        fits = {}
        for setup in setups:
            entry: dict[str, Any] = {"pair": setup.pair, "factor": setup.factor,
                                     "response": setup.response, "measured": setup.measured,
                                     "notes": setup.notes}
            summary["setups"][setup.name] = entry
            rows = [by_id[s.point_id] for s in setup.sweep if s.point_id in by_id]
            failed = [r for r in rows if r["status"] != "ok"]
            entry["n_points"], entry["n_failed"] = len(rows), len(failed)
            if failed:
                reasons = "; ".join(f"runs/{r['point_id']}: {r['reason']}" for r in failed[:3])
                summary["warnings"].append(f"{setup.name}: {len(failed)} failed point(s): {reasons}")
                if not drop_failed:
                    entry["error"] = (f"{len(failed)} sweep point(s) failed; fix them or pass "
                                      "--drop-failed to fit the remaining points")
                    continue
            ok = [r for r in rows if r["status"] == "ok"]
            x = [r["labels"][setup.factor] for r in ok]
            y = [r["responses"][setup.response] for r in ok]
            if len(set(x)) < 3:
                entry["error"] = f"only {len(set(x))} distinct successful points; need 3"
                continue
            fit = fit_polynomial(x, y, degree=2)
            fits[setup.name] = fit
            entry["fit"] = {
                "coefficients": {"1": fit.coefficients[0], setup.factor: fit.coefficients[1],
                                 f"{setup.factor}^2": fit.coefficients[2]},
                "r2": fit.r2, "equation": fit.equation(setup.factor, setup.response),
            }
            entry["points"] = [{setup.factor: xi, setup.response: yi} for xi, yi in zip(x, y, strict=True)]
            if setup.reference is not None:
                devs = [(yi - setup.reference(xi)) / setup.reference(xi) * 100 for xi, yi in zip(x, y, strict=True)]
                entry["reference"] = {"formula": setup.reference_label,
                                      "deviation_pct_min": min(devs), "deviation_pct_max": max(devs),
                                      "per_point_pct": devs}
            try:
                inv = invert_curve(fit, setup.measured)
            except Exception as err:  # StatsError: the measured value is out of the curve's reach
                entry["error"] = str(err)
                summary["warnings"].append(f"{setup.name}: {err}")
                continue
            entry["inversion"] = {"x": inv.x, "roots": list(inv.roots),
                                  "extrapolated": inv.extrapolated, "range": list(inv.range)}
            if inv.extrapolated:
                summary["warnings"].append(
                    f"{setup.name}: calibrated {setup.factor} = {inv.x:.4g} lies outside the swept "
                    f"range {inv.range[0]:.4g}–{inv.range[1]:.4g} (extrapolated); widen the sweep")
            entry["calibrated"] = inv.x
            summary["calibrated"][f"{setup.pair}.{setup.factor}"] = round(inv.x, 6)
            if verify:
                verify_specs.append((setup, setup.make_point(round(inv.x, 6), "verify")))
        # The curves are known now: draw them while LIGGGHTS verifies (the star marks the
        # calibrated value at the measured response), so plotting adds no wall time.
        plotter = _PlotThread(setups, summary, out_dir, fits) if plots else None
        if verify_specs:
            vbatch = run_points([s for _, s in verify_specs], out_dir, settings, executor=executor,
                                progress=progress, description=f"{test}/verify")
            vby_id = {r["point_id"]: r for r in vbatch.results}
            all_results += vbatch.results
            for setup, spec in verify_specs:
                entry = summary["setups"][setup.name]
                result = vby_id.get(spec.point_id)
                if result is None or result["status"] != "ok":
                    reason = result["reason"] if result else "not run"
                    entry["verification"] = {"status": "failed", "reason": reason,
                                             "run_dir": f"runs/{spec.point_id}"}
                    summary["warnings"].append(f"{setup.name}: verification run failed: {reason}")
                    continue
                value = result["responses"][setup.response]
                entry["verification"] = {
                    "status": "ok", setup.factor: spec.labels[setup.factor],
                    setup.response: value,
                    "rel_error_pct": abs(value - setup.measured) / setup.measured * 100,
                    "run_dir": f"runs/{spec.point_id}",
                }
        frame = results_frame(all_results)
        frame.to_csv(out_dir / "results.csv", index=False)
        summary["runs"] = _run_counts(all_results, batch)
        summary["status"] = "ok" if all("calibrated" in e for e in summary["setups"].values()) \
            else "incomplete"
        if plotter is not None:
            summary["plots"] = plotter.result()
        write_json_atomic(out_dir / "summary.json", summary)
    return summary


def _run_counts(results: list[dict], batch: BatchOutcome) -> dict:
    return {
        "total": len(results),
        "run_now": sum(1 for r in results if not r.get("cached")),
        "reused": sum(1 for r in results if r.get("cached")),
        "failed": sum(1 for r in results if r.get("status") != "ok"),
        "liggghts_wall_s": round(sum(r.get("wall_s") or 0.0 for r in results), 3),
    }


def _prewarm_imports(plots: bool) -> None:
    """Import pandas (and matplotlib) while the first LIGGGHTS runs start, not after them."""
    import importlib
    import threading

    names = ["pandas"] + (["matplotlib.figure", "matplotlib.backends.backend_agg"] if plots else [])
    threading.Thread(target=lambda: [importlib.import_module(n) for n in names],
                     name="cotcal-imports", daemon=True).start()


class _PlotThread:
    """Render the setup plots in a background thread; ``result()`` waits for the file names."""

    def __init__(self, setups: list[SweepSetup], summary: dict, out_dir: Path, fits: dict):
        import threading

        self._paths: dict[str, str] = {}
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(setups, summary, out_dir, fits),
                                        name="cotcal-plots", daemon=True)
        self._thread.start()

    def _run(self, setups, summary, out_dir, fits) -> None:
        try:
            self._paths = _plot_setups(setups, summary, out_dir, fits)
        except BaseException as err:  # re-raised in the main thread
            self._error = err

    def result(self) -> dict[str, str]:
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._paths


def _plot_setups(setups: list[SweepSetup], summary: dict, out_dir: Path, fits: dict) -> dict[str, str]:
    from cotcal.stats.plots import plot_curve

    paths = {}
    for setup in setups:
        entry = summary["setups"][setup.name]
        if "points" not in entry:
            continue
        x = [p[setup.factor] for p in entry["points"]]
        y = [p[setup.response] for p in entry["points"]]
        fit = fits[setup.name]
        path = out_dir / f"{setup.name}.png"
        solution = (entry["calibrated"], setup.measured) if "calibrated" in entry else None
        plot_curve(fit, x, y, target=setup.measured, solution=solution, path=path,
                   xlabel=setup.factor_label, ylabel=setup.response_label,
                   title=f"{summary['test']}: {setup.name}")
        paths[setup.name] = path.name
    return paths


def run_test_campaign(test: str, case, out_dir: Path, settings: RunnerSettings, executor, *,
                      progress: bool = True, quick: bool = False, drop_failed: bool = False,
                      retry_failed: bool = False, verify: bool = True, plots: bool = True) -> dict:
    """The campaign of one virtual test: sweep tests here, a multi-stage test through its
    calibration strategy (:data:`STRATEGIES`), a validation through its campaign
    (:data:`VALIDATIONS`). Used by ``cotcal run`` and ``cotcal reproduce`` alike."""
    from cotcal.config import case_hash, case_path
    from cotcal.vtests import custom_name, get_test

    if custom_name(test, case) is not None:
        raise ConfigError(f"{test} is a case-defined test: it has no calibration campaign of its "
                          f"own; run it with `cotcal simulate {test} CASE`")
    driver = campaign_driver(test)
    if driver is not None:
        return driver.run_campaign(case, out_dir, settings, executor=executor, progress=progress,
                                   quick=quick)
    module = get_test(test)
    context = {"case": case_path(case), "case_name": case.case.name, "case_hash": case_hash(case),
               "liggghts": settings.executable, "out_dir": str(out_dir)}
    return run_sweep_campaign(test, module.sweep_setups(case), out_dir, settings, executor=executor,
                              progress=progress, drop_failed=drop_failed, retry_failed=retry_failed,
                              verify=verify, plots=plots, context=context)


#: Virtual tests calibrated by a multi-stage strategy rather than a sweep: the test module knows
#: how to run and measure one point, the strategy (``cotcal.calibrate.*``) which points to run.
STRATEGIES = {"repose": "cotcal.calibrate.paper"}
#: Validation campaigns (no calibration): conditions × replicates and their comparison.
VALIDATIONS = {"spread": "cotcal.vtests.spread_campaign"}


def strategy_for(test: str):
    """The calibration-strategy module of ``test`` (``run_campaign``, ``stage_run_counts``,
    ``print_summary``), or None for sweep tests and the spread validation."""
    import importlib

    return importlib.import_module(STRATEGIES[test]) if test in STRATEGIES else None


def campaign_driver(test: str):
    """The module that runs ``test``'s whole campaign (``run_campaign``, ``print_summary``): its
    strategy or its validation campaign; None for a sweep test (run here)."""
    import importlib

    name = STRATEGIES.get(test) or VALIDATIONS.get(test)
    return importlib.import_module(name) if name else None


def plan_test(test: str, case) -> list[dict]:
    """Rows of ``cotcal plan``: one per setup (sweep tests) or per strategy stage (repose)."""
    from cotcal.vtests import get_test

    module = get_test(test, case)
    strategy = strategy_for(test)
    if strategy is None:
        return module.plan(case)
    cost = module.run_cost(case)
    return [{"setup": stage, "atoms": cost["atoms"], "runs": runs,
             **{k: v for k, v in cost.items() if k != "atoms"}}
            for stage, runs in strategy.stage_run_counts(case).items()]


def summary_printer(test: str):
    """The function that prints a campaign summary of ``test`` for people, or None (JSON)."""
    from cotcal.vtests import get_test

    return getattr(campaign_driver(test) or get_test(test), "print_summary", None)
