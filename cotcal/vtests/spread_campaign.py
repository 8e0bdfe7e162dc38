"""The spreading validation campaign: every condition × replicate, the summary (statistics in
:mod:`cotcal.vtests.spread_summary`: intervals, the bench's effects, replicate sizing, verdict),
plots, report rows and the printed digest (``cotcal run spread``, exit 1 unless status ``ok``).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import statistics
from pathlib import Path
from typing import Any

import numpy as np

from cotcal import __version__
from cotcal.analysis.spreading import layer_density
from cotcal.config import Case, SpreadTest, case_hash, case_path
from cotcal.errors import ConfigError
from cotcal.runner import RunnerSettings
from cotcal.vtests import spread_checks
from cotcal.vtests.spread import (
    NAME,
    level_case,
    make_point,
    mixture,
    stalk_material,
    test_config,
    timestep,
)
from cotcal.vtests.spread_identify import identification_points, identify
from cotcal.vtests.spread_identify import plot as plot_identification
from cotcal.vtests.spread_measure import write_series
from cotcal.vtests.spread_mechanisms import mechanisms
from cotcal.vtests.spread_summary import summarise
from cotcal.workspace import PointSpec


def campaign_points(case: Case, *, quick: bool = False) -> list[PointSpec]:
    """Every condition × replicate; the first condition's replicate 0 writes the dense series."""
    test = test_config(case)
    replicates = 1 if quick else test.replicates
    specs = []
    for ci, condition in enumerate(test.conditions):
        for k in range(replicates):
            specs.append(make_point(case, condition, k, series=(ci == 0 and k == 0)))
    return specs


def settings_report(case: Case, test: SpreadTest) -> dict[str, Any]:
    dt, t_r = timestep(case, test)
    stalk = stalk_material(case, test)
    return {
        "stalk_youngs_modulus_pa": stalk.youngs_modulus,
        "stalk_youngs_modulus_paper_pa": case.materials[test.stalk].youngs_modulus,
        "stalk_youngs_modulus_scale": test.stalk_youngs_modulus_scale,
        "timestep_s": dt, "rayleigh_time_s": t_r, "timestep_fraction": test.timestep_fraction,
        "visible_threshold": test.visible_threshold, "pixel_m": test.pixel,
        "rolling_model": test.rolling_model, "size_scales": list(test.size_scales),
        "vibration": {"amplitude_m": test.vibration_amplitude,
                      "stroke_deg_above_horizontal": test.vibration_angle_deg},
        "belt_speed_m_s": test.belt_speed, "box_size_m": list(test.box_size),
        "gate_gap_m": test.gate_gap, "trough_length_m": test.trough_length,
        "one_layer_kg_m2": layer_density(test.stalk_sphere_diameter,
                                         case.materials[test.stalk].density),
        "floor_height_m": test.floor_height, "baffle_length_m": test.baffle_length,
        "factory_size_m": list(test.factory_size), "fill_time_s": test.fill_time,
        "max_vibration_time_s": test.max_vibration_time, "settle_time_s": test.settle_time,
        "empty_stalk_fraction": test.empty_stalk_fraction, "replicates": test.replicates,
        "pairs": {k: v.model_dump() for k, v in case.pairs.items()},
    }


def run_campaign(case: Case, out_dir: Path, settings: RunnerSettings, *, executor=None,
                 progress: bool = True, quick: bool = False, retry_failed: bool = False,
                 plots: bool = True, context: dict[str, Any] | None = None) -> dict:
    """All conditions × replicates in one batch → results.csv, summary.json, PNGs, series/."""
    from cotcal.campaign import results_frame
    from cotcal.pipeline import LocalExecutor, run_points
    from cotcal.workspace import CampaignLock, write_json_atomic

    test = test_config(case)
    if settings.mpi_ranks > 1:
        raise ConfigError(
            "spread runs serially: parallel insertion silently loses atoms and multisphere gains "
            "0.66–1.03× on 2 ranks (notes section 11); run replicates side by side with --jobs "
            "and set [liggghts] mpi_ranks = 1")
    if test.timeout_s:
        settings = dataclasses.replace(settings, timeout_s=test.timeout_s)
    out_dir = Path(out_dir)
    warnings: list[str] = []
    if test.stalk_youngs_modulus_scale != 1.0:
        stalk = stalk_material(case, test)
        warnings.append(
            f"stalk Young's modulus reduced {1 / test.stalk_youngs_modulus_scale:.3g}× for cost "
            f"({case.materials[test.stalk].youngs_modulus:.3g} → {stalk.youngs_modulus:.3g} Pa, "
            "tests.spread.stalk_youngs_modulus_scale); the stalk contacts are softer than the "
            "paper's")
    summary: dict[str, Any] = {
        "test": NAME, "cotcal_version": __version__, "case": case_path(case),
        "case_name": case.case.name, "case_hash": case_hash(case), "liggghts":
            settings.executable, "out_dir": str(out_dir), **(context or {}),
        "quick": quick, "settings": settings_report(case, test),
        "mixture": mixture(case, test).report(), "warnings": warnings,
    }
    executor = executor or LocalExecutor(1)
    with CampaignLock(out_dir):
        identified: list[dict] = []
        if test.identification is not None and quick:
            ident = test.identification
            value = getattr(test, ident.parameter)
            summary["identification"] = {
                "skipped": True, "parameter": ident.parameter, "value": value,
                "line": (f"quick mode: {ident.parameter} NOT identified; every condition runs at "
                         f"the case's value {value:g} (full mode: cotcal run spread)")}
        elif test.identification is not None:  # the protocol: identify first, then predict
            id_batch = run_points(identification_points(case, quick=quick), out_dir, settings,
                                  executor=executor, progress=progress,
                                  retry_failed=retry_failed, description="spread/identification")
            identified = id_batch.results
            summary["identification"] = identify(case, identified)
            if not summary["identification"]["identified"]:
                return _not_identified(summary, identified, out_dir)
            case = level_case(case, summary["identification"]["value"])
            test = test_config(case)
            summary["settings"] = settings_report(case, test)
        specs = campaign_points(case, quick=quick)
        if not quick:  # the test's checks on itself: wrong parameters, a stiffer stalk
            specs += spread_checks.check_points(case)
        batch = run_points(specs, out_dir, settings, executor=executor,
                           progress=progress, retry_failed=retry_failed,
                           description="spread/runs")
        results = batch.results
        frame = results_frame(identified + results)
        frame.to_csv(out_dir / "results.csv", index=False)
        summary.update(summarise(test, results))
        summary["mechanisms"] = mechanisms(test, results, _stalk_wall_friction(case, test))
        if summary.get("modulus_check") and summary["modulus_check"]["complete"] \
                and not summary["modulus_check"]["reduction_kept"]:
            warnings.append(summary["modulus_check"]["line"])
        ok = [r for r in results if r.get("status") == "ok"]
        wall = [r["wall_s"] for r in ok if r.get("wall_s")]
        sim = [r["responses"]["sim_time_s"] for r in ok]
        summary["runs"] = {
            "total": len(results), "run_now": batch.n_run, "reused": batch.n_cached,
            "failed": batch.n_failed, "liggghts_wall_s": round(sum(wall), 1),
            "wall_s_per_run_mean": statistics.fmean(wall) if wall else math.nan,
            "sim_time_s_per_run_mean": statistics.fmean(sim) if sim else math.nan,
            "wall_s_per_simulated_s": (sum(r["responses"]["loop_s"] for r in ok) / sum(sim))
            if sim else math.nan,
        }
        for r in results:
            if r.get("status") != "ok":
                variant = f", {r['labels']['variant']}" if r["labels"].get("variant") else ""
                warnings.append(f"runs/{r['point_id']} ({r['labels']['condition']}{variant}, "
                                f"replicate {r['labels']['replicate']}) failed: "
                                f"{r.get('reason', '')}")
            for w in r.get("warnings", []):
                if not w.startswith("WARNING"):
                    warnings.append(f"runs/{r['point_id']}: {w}")
        by_id = {r["point_id"]: r for r in results}
        series = [(s, by_id[s.point_id]) for s in specs if s.labels["series"]
                  and by_id.get(s.point_id, {}).get("status") == "ok"]
        if series:
            spec, result = series[0]
            run_dir = out_dir / "runs" / result["point_id"]
            pvd = write_series(run_dir, out_dir / "series", dt=spec.measure_options["dt"])
            summary["series"] = str(pvd.relative_to(out_dir))
        if plots:
            paths = _plots(test, summary, results, out_dir)
            # report.html shows every `plots` entry: the charts and one top view per condition
            summary["plots"] = {"bar_chart": paths["bar_chart"],
                                **({"effects_chart": paths["effects_chart"]}
                                   if paths["effects_chart"] else {}),
                                **{f"top_view_{c}": p for c, p in paths["top_view_per_condition"]
                                   .items()}}
            summary["top_views"] = paths["top_views"]
            if identified and (png := plot_identification(summary["identification"], identified,
                                                          out_dir)):
                summary["plots"]["identification"] = png
        if batch.n_failed or (identified and summary["identification"]["runs_failed"]):
            # summarise counts failed results; the batches have the last word
            summary["status"] = "incomplete"
        summary["report_rows"] = report_rows(summary)
        write_json_atomic(out_dir / "summary.json", summary)
    return summary


def _stalk_wall_friction(case: Case, test: SpreadTest) -> float:
    return case.pair(test.stalk, test.wall).static_friction


def _not_identified(summary: dict, identified: list[dict], out_dir: Path) -> dict:
    """The protocol stops here: without its identified value nothing can be predicted."""
    from cotcal.campaign import results_frame
    from cotcal.workspace import write_json_atomic

    results_frame(identified).to_csv(out_dir / "results.csv", index=False)
    if png := plot_identification(summary["identification"], identified, out_dir):
        summary["plots"] = {"identification": png}
    summary["status"] = "not_validated"
    summary["validation"] = {"passed": False, "reasons": [summary["identification"]["line"]],
                             "line": "no condition was predicted (the protocol stops here)"}
    ok = [r for r in identified if r.get("status") == "ok"]
    summary["runs"] = {"total": len(identified), "failed": summary["identification"][
        "runs_failed"], "liggghts_wall_s": round(sum(r.get("wall_s") or 0 for r in ok), 1)}
    summary["report_rows"] = {"status": "not_validated",
                              **_identification_rows(summary["identification"])}
    write_json_atomic(out_dir / "summary.json", summary)
    return summary


def _ci_errors(entries: list[dict]) -> tuple[list[float], np.ndarray]:
    """Means and the asymmetric error bars of their 95 % intervals (0 where there is none)."""
    means = [e.get("mean_pct", np.nan) for e in entries]
    err = np.zeros((2, len(entries)))
    for i, e in enumerate(entries):
        lo, hi = e.get("ci95_pct", (math.nan, math.nan))
        if math.isfinite(lo):
            err[:, i] = (means[i] - lo, hi - means[i])
    return means, err


def _plots(test: SpreadTest, summary: dict, results: list[dict], out_dir: Path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: dict[str, Any] = {}
    names = [c.name for c in test.conditions]
    entries = [summary["conditions"][n] for n in names]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.bar(x - 0.27, [e["measured_pct"] for e in entries], 0.27, label="bench (paper)",
           color="0.55")
    ax.bar(x, [e["paper_simulated_pct"] or np.nan for e in entries], 0.27,
           label="EDEM (paper)", color="0.8")
    means, err = _ci_errors(entries)
    ax.bar(x + 0.27, means, 0.27, yerr=err, capsize=3, label="cotcal LIGGGHTS (mean, 95 % CI)",
           color="tab:green")
    for i, e in enumerate(entries):
        ax.plot([x[i] + 0.27] * len(e["replicates_pct"]), e["replicates_pct"], "k.", ms=4)
        top = max([means[i] + err[1, i]] + list(e["replicates_pct"])) \
            if e["replicates_pct"] else 0.0
        ax.annotate(f"n = {e['n_ok']}", (x[i] + 0.27, top), textcoords="offset points",
                    xytext=(0, 3), ha="center", fontsize=7)
    ax.set_xticks(x, [f"{n}\n{e['freq_hz']:g} Hz, {e['baffle_deg']:g}°"
                      for n, e in zip(names, entries, strict=True)])
    ax.set_ylabel("residues exposed on the surface η [%]")
    ax.set_ylim(0, 120)
    scale = test.stalk_youngs_modulus_scale
    paper = summary.get("paper_mean_relative_error_pct")
    ax.set_title(f"spread validation: mean relative error "
                 f"{summary['mean_relative_error_pct']:.2f} %"
                 + (f" (paper {paper:g} %)" if paper is not None else "")
                 + (f"; stalk E × {scale:g}" if scale != 1 else ""), fontsize=9)
    ax.legend(fontsize=8, loc="upper center", ncol=3)
    fig.tight_layout()
    fig.savefig(out_dir / "spread.png", dpi=110)
    plt.close(fig)
    paths["bar_chart"] = "spread.png"
    paths["effects_chart"] = _effects_plot(summary["effects"], out_dir, plt)
    views = out_dir / "top_views"
    views.mkdir(exist_ok=True)
    copied, first = [], {}
    for r in sorted(results, key=lambda r: r["labels"].get("replicate", 0)):
        src = out_dir / "runs" / r["point_id"] / "top_view.png"
        if r.get("status") == "ok" and src.exists():
            variant = r["labels"].get("variant")
            dest = views / (f"{r['labels']['condition']}{f'_{variant}' if variant else ''}"
                            f"_r{r['labels']['replicate']}.png")
            shutil.copyfile(src, dest)
            copied.append(str(dest.relative_to(out_dir)))
            if not variant:
                first.setdefault(r["labels"]["condition"], copied[-1])
    paths["top_views"] = copied
    paths["top_view_per_condition"] = {n: first[n] for n in names if n in first}
    return paths


def _effects_plot(effects: dict[str, dict], out_dir: Path, plt) -> str | None:
    """Each effect: the paired 95 % CI (common seeds), the Welch CI of the same runs, the bench."""
    if not effects:
        return None
    items = list(effects.values())
    y = np.arange(len(items))[::-1]
    fig, ax = plt.subplots(figsize=(7.5, 1.2 + 0.6 * len(items)))
    ax.axvline(0, color="0.6", lw=0.8)
    for yi, e in zip(y, items, strict=True):
        for ci, dy, style, label in ((e["ci95"], 0.12, "tab:green", "paired 95 % CI"),
                                     (e["welch_ci95"], -0.12, "0.5", "unpaired (Welch) 95 % CI")):
            if math.isfinite(ci[0]):
                ax.plot(ci, [yi + dy] * 2, color=style, lw=3 if dy > 0 else 1.5,
                        label=label if yi == y[0] else None)
        ax.plot(e["sim_mean"], yi + 0.12, "o", color="tab:green", ms=4)
        ax.plot(e["bench"], yi, "kx", ms=7, label="bench" if yi == y[0] else None)
    ax.set_yticks(y, [f"{e['label']} (n = {e['n_pairs']})" for e in items], fontsize=8)
    ax.set_xlabel("effect on η [points]")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(out_dir / "spread_effects.png", dpi=110)
    plt.close(fig)
    return "spread_effects.png"


def _num(value: float, fmt: str = ".2f") -> str:
    return f"{value:{fmt}}" if isinstance(value, (int, float)) and math.isfinite(value) else "—"


def _identification_rows(ident: dict | None) -> dict[str, Any]:
    rows: dict[str, Any] = {}
    if ident and ident.get("skipped"):
        rows["identification (the protocol's one machine unknown)"] = ident["line"]
    elif ident:
        rows["identification (the protocol's one machine unknown)"] = {
            "result": ident["line"], "criterion": ident.get("criterion") or "—",
            "search range": f"{ident['search_range'][0]:g} … {ident['search_range'][1]:g}",
            **({"consistent set (levels whose 95 % CI of η holds the bench's)":
                ", ".join(f"{v:g}" for v in ident["consistent_levels"]) or "none",
                "predicted at": f"{ident['value']:g}" if ident.get("identified") else "—"}
               if ident.get("method") == "consistent_set" else {}),
            **{f"level {k}": (f"η {v['mean_pct']:.2f} % (95 % CI {_num(v['ci95_pct'][0])} … "
                              f"{_num(v['ci95_pct'][1])}, n = {v['n']}); discharge "
                              f"{_num(v['discharge_rate_kg_s_mean'], '.3f')} kg/s; stalk layers "
                              f"{_num(v['belt_layers_weighted_mean'])}")
               for k, v in ident["per_level"].items()}}
    return rows


def report_rows(summary: dict) -> dict[str, Any]:
    """Quantity → value lines for ``cotcal report`` (dict values render as small tables)."""
    rows: dict[str, Any] = {"status": summary.get("status", "?")}
    rows.update(_identification_rows(summary.get("identification")))
    if summary.get("predicted_conditions"):
        rows["predicted conditions' mean relative error %"] = summary[
            "predicted_mean_relative_error_pct"]
    for group in ("frequency", "baffle"):
        for m in (summary.get("mechanisms") or {}).get(group, []):
            key = (f"mechanism: frequency → discharge at baffle {m['baffle_deg']:g}°"
                   if group == "frequency" else
                   f"mechanism: baffle → discharge at {m['frequency_hz']:g} Hz")
            rows[key] = m["line"]
    val = summary.get("validation")
    if val:
        rows["validation"] = {
            "passed": val["passed"],
            "mean relative error %": f"{_num(val['mean_relative_error_pct'])} (tolerance "
                                     f"{val['tolerance_pct']:g} %)",
            "effects resolved with the bench's sign": f"{val['effects_sign_matched']} of "
                                                      f"{val['effects']}",
            **({"why not": "; ".join(val["reasons"])} if val["reasons"] else {})}
    for name, e in summary["conditions"].items():
        label = f"{name} ({e['freq_hz']:g} Hz, baffle {e['baffle_deg']:g}°) η %"
        if "mean_pct" in e:
            lo, hi = e["ci95_pct"]
            ci = f" (95 % CI {lo:.2f} … {hi:.2f})" if math.isfinite(lo) else ""
            rows[label] = {
                **({"role": e["role"]} if e.get("role") else {}),
                "cotcal": f"{e['mean_pct']:.2f}{ci}, n = {e['n_ok']}",
                "bench (measured)": f"{e['measured_pct']:g}, error {e['rel_error_pct']:.2f} %",
                "paper's EDEM": (f"{e['paper_simulated_pct']:g} (error "
                                 f"{_num(e.get('paper_rel_error_pct'))} %)"
                                 if e.get("paper_simulated_pct") else "—"),
                "stalk layers on the belt (cell-weighted)": _num(
                    e.get("belt_layers_weighted_mean", math.nan)),
                "discharge 5–95 %, s": _num(e.get("discharge_time_s_mean", math.nan)),
                "discharge rate, kg/s": _num(e.get("discharge_rate_kg_s_mean", math.nan), ".3f"),
                "box emptied": f"{e.get('box_emptied', 0)} of {e['n_ok']}"}
        else:
            rows[label] = f"no successful run (measured {e['measured_pct']:g})"
    rows["mean relative error %"] = summary["mean_relative_error_pct"]
    if summary.get("paper_mean_relative_error_pct") is not None:
        source = summary.get("paper_mean_relative_error_source")
        rows[f"paper mean relative error %{f' ({source})' if source else ''}"] = \
            summary["paper_mean_relative_error_pct"]
    for e in summary.get("effects", {}).values():
        lo, hi = e["ci95"]
        wlo, whi = e["welch_ci95"]
        rows[f"{e['label']}, points"] = {
            "cotcal (paired)": f"{_num(e['sim_mean'], '+.2f')} (95 % CI {_num(lo, '+.2f')} … "
                               f"{_num(hi, '+.2f')}, n = {e['n_pairs']} pairs)",
            "unpaired (Welch) CI": f"{_num(wlo, '+.2f')} … {_num(whi, '+.2f')}",
            "pair correlation": e["correlation"], "bench": f"{e['bench']:+.2f}",
            "resolved": e["resolved"], "sign matches bench": e["sign_matches_bench"]}
    power = summary.get("power")
    if power:
        target = power["target_half_width_pct"]
        rows[f"replicates for ±{target:g} points (95 %)"] = {
            **{name: p["line"] for name, p in power["conditions"].items()},
            **{summary["effects"][k]["label"]: p["line"] + (
                f" (unpaired: n = {p['replicates_needed_unpaired']})"
                if p["replicates_needed_unpaired"] else "")
               for k, p in power["effects"].items()},
            "verdict": power["line"]}
    rows.update(spread_checks.report_rows(summary))
    settings = summary["settings"]
    rows["stalk E, Pa (scale)"] = (f"{settings['stalk_youngs_modulus_pa']:.3g} "
                                   f"({settings['stalk_youngs_modulus_scale']:g})")
    rows["visible threshold"] = settings["visible_threshold"]
    runs = summary.get("runs", {})
    rows["wall s per run"] = runs.get("wall_s_per_run_mean", math.nan)
    rows["wall s per simulated s"] = runs.get("wall_s_per_simulated_s", math.nan)
    return rows


def print_summary(summary: dict, echo) -> None:
    """Human-readable closing lines of ``cotcal run spread``."""
    runs = summary["runs"]
    ident = summary.get("identification") or {}
    if ident and not ident.get("skipped") and not ident.get("identified"):
        echo(f"spread: {runs['total']} identification runs ({runs['failed']} failed) → "
             f"{summary['out_dir']}")
        for level, v in ident["per_level"].items():
            lo, hi = v["ci95_pct"]
            echo(f"  {ident['parameter']} = {level}: η {v['mean_pct']:.2f} % (95 % CI "
                 f"{_num(lo)} … {_num(hi)}, n = {v['n']}), discharge "
                 f"{_num(v['discharge_rate_kg_s_mean'], '.3f')} kg/s")
        echo(f"  NOT VALIDATED: {ident['line']}; no condition was predicted")
        return
    echo(f"spread: {runs['total']} simulations ({runs['run_now']} run now, {runs['reused']} "
         f"reused, {runs['failed']} failed) → {summary['out_dir']}")
    scale = summary["settings"]["stalk_youngs_modulus_scale"]
    echo(f"  stalk E {summary['settings']['stalk_youngs_modulus_pa']:.3g} Pa (scale {scale:g}), "
         f"dt {summary['settings']['timestep_s']:.3g} s, visible threshold "
         f"{summary['settings']['visible_threshold']:.0%}")
    for name, e in summary["conditions"].items():
        if "mean_pct" in e:
            lo, hi = e["ci95_pct"]
            ci = f" (95 % CI {lo:.2f} … {hi:.2f})" if math.isfinite(lo) else ""
            echo(f"  {name} ({e['freq_hz']:g} Hz, {e['baffle_deg']:g}°): η = {e['mean_pct']:.2f} %"
                 f"{ci}, n = {e['n_ok']}, vs measured {e['measured_pct']:g} % → error "
                 f"{e['rel_error_pct']:.2f} %")
            if math.isfinite(e.get("belt_kg_m2_mean", math.nan)):
                echo(f"    belt {e['belt_kg_m2_mean']:.2f} kg/m² ({e['belt_layers_mean']:.2f} "
                     f"stalk layers; cells {e['belt_layers_weighted_mean']:.2f}), discharge "
                     f"5–95 % in {e['discharge_time_s_mean']:.1f} s")
        else:
            echo(f"  {name}: no successful run")
    if summary.get("identification"):
        echo(f"  {summary['identification']['line']}")
    for group in ("frequency", "baffle"):
        for m in (summary.get("mechanisms") or {}).get(group, []):
            echo(f"  mechanism ({group}): {m['line']}")
    for e in summary.get("effects", {}).values():
        lo, hi = e["ci95"]
        wlo, whi = e["welch_ci95"]
        echo(f"  {e['label']}: {_num(e['sim_mean'], '+.2f')} (paired CI {_num(lo, '+.2f')} … "
             f"{_num(hi, '+.2f')}, Welch {_num(wlo, '+.2f')} … {_num(whi, '+.2f')}, "
             f"n = {e['n_pairs']}) vs bench {e['bench']:+.2f}")
    paper = summary.get("paper_mean_relative_error_pct")
    echo(f"  mean relative error {summary['mean_relative_error_pct']:.2f} %"
         + (f" (paper {paper:g} %)" if paper is not None else "")
         + f"; {runs['wall_s_per_simulated_s']:.1f} s wall per simulated s, "
         f"{runs['wall_s_per_run_mean']:.0f} s per run")
    if summary.get("power"):
        echo(f"  power: {summary['power']['line']}")
    spread_checks.print_lines(summary, echo)
    if summary.get("validation"):
        verdict = {"ok": "validated", "not_validated": "NOT VALIDATED",
                   "incomplete": "INCOMPLETE"}.get(summary.get("status"), summary.get("status"))
        echo(f"  {verdict}: {summary['validation']['line']}")
