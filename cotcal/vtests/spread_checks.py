"""The spread validation's two checks on itself (full mode only), run in the campaign's batch:

- **sensitivity**: can the test tell the case's parameters from wrong ones? Each variant of
  ``[tests.spread.sensitivity]`` (dotted keys, as ``--set`` takes them) runs at one condition on
  the main campaign's seeds and is compared with the case's runs by paired differences. If no
  variant moves η beyond its 95 % interval, the summary says plainly that this test cannot tell
  them apart, and the validation fails on it.
- **modulus check**: the stalk Young's modulus is reduced for cost; ``[tests.spread.modulus_check]``
  runs one condition at a stiffer stalk on the same seeds. The reduction is kept only if neither
  η nor the stalk layer density on the belt moves beyond its 95 % interval.

Points carry ``labels["check"]`` (``sensitivity`` | ``modulus``) and ``labels["variant"]``; the
main campaign's points carry neither.
"""

from __future__ import annotations

import math
from typing import Any

from cotcal.config import Case, SpreadTest
from cotcal.stats.effects import effect, t_interval
from cotcal.vtests.spread import (
    check_runs,
    make_point,
    modulus_check_applies,
    run_seed,
)
from cotcal.workspace import PointSpec

RESPONSE = "exposed_fraction_pct"
LAYERS = "belt_layers"


def check_points(case: Case) -> list[PointSpec]:
    """The sensitivity variants' and the stiff stalk's runs (replicates 0..n−1 = the main
    campaign's seeds at the same condition)."""
    return [make_point(c.case, c.condition, k, check=(c.kind, c.name))
            for c in check_runs(case) for k in range(c.runs)]


def _by_seed(results: list[dict], key: str = RESPONSE) -> dict[Any, float]:
    out = {}
    for r in results:
        value = r.get("responses", {}).get(key)
        if r.get("status") == "ok" and isinstance(value, (int, float)) and math.isfinite(value):
            out[r["labels"]["seed"]] = float(value)
    return out


def _mean_ci(values: dict[Any, float]) -> dict[str, Any]:
    vals = list(values.values())
    return {"n": len(vals), "mean": sum(vals) / len(vals) if vals else math.nan,
            "ci95": list(t_interval(vals)) if len(vals) > 1 else [math.nan, math.nan]}


def _interval(e: dict, unit: str = "points", fmt: str = "+.2f") -> str:
    lo, hi = e["ci95"]
    ci = f"95 % CI {lo:{fmt}} … {hi:{fmt}}" if math.isfinite(lo) else "no CI"
    return f"{e['sim_mean']:{fmt}} {unit} ({ci}, n = {e['n_pairs']} pairs)"


def sensitivity(test: SpreadTest, main: list[dict], checks: list[dict]) -> dict[str, Any] | None:
    """Each variant − the case, paired over common seeds at the sensitivity condition."""
    return _variants(test, test.sensitivity, "sensitivity", main, checks)


def second_value(test: SpreadTest, main: list[dict], checks: list[dict]) -> dict[str, Any] | None:
    """The most influential other machine unknown at its second defensible value − the case's,
    paired over common seeds: how much the predictions depend on that choice."""
    out = _variants(test, test.second_value, "second_value", main, checks)
    if out and out["complete"]:
        moved = [v for v in out["variants"] if v["moves"]]
        out["line"] = ("; ".join(
            f"`{v['name']}` moves η {_interval(v['difference'])}" for v in out["variants"])
            + (": THE PREDICTIONS DEPEND ON THIS CHOICE beyond their noise" if moved
               else ": inside the noise at this n"))
    return out


def _variants(test: SpreadTest, sens, kind: str, main: list[dict],
              checks: list[dict]) -> dict[str, Any] | None:
    if sens is None:
        return None
    seeds = {run_seed(test, k) for k in range(sens.replicates or test.replicates)}
    reference = {k: v for k, v in _by_seed([r for r in main if r["labels"]["condition"]
                                            == sens.condition]).items() if k in seeds}
    variants = []
    for variant in sens.variants:
        runs = [r for r in checks if r["labels"].get("check") == kind
                and r["labels"].get("variant") == variant.name]
        values = _by_seed(runs)
        diff = effect(values, reference)
        variants.append({"name": variant.name, "description": variant.description,
                         "overrides": dict(variant.overrides), **_mean_ci(values),
                         "n_failed": sum(1 for r in runs if r.get("status") != "ok"),
                         "difference": diff, "moves": diff["resolved"]})
    ref = _mean_ci(reference)
    complete = all(v["n"] >= 2 and v["difference"]["n_pairs"] >= 2 for v in variants)
    moved = [v for v in variants if v["moves"]]
    if not complete:
        line = "sensitivity incomplete: a variant has fewer than two paired runs"
    elif moved:
        line = ("the test can tell the case's parameters from " + "; ".join(
            f"`{v['name']}` (η {_interval(v['difference'])})" for v in moved))
    else:
        worst = max(variants, key=lambda v: abs(v["difference"]["sim_mean"]))
        line = ("THIS TEST CANNOT TELL the case's parameters from the wrong ones: no variant moves "
                f"η beyond its noise (largest: `{worst['name']}`, "
                f"{_interval(worst['difference'])})")
    return {"condition": sens.condition, "reference": ref, "variants": variants,
            "complete": complete, "discriminates": bool(complete and moved), "line": line}


def modulus_check(test: SpreadTest, main: list[dict], checks: list[dict]) -> dict[str, Any] | None:
    """Stiff − reduced stalk modulus on common seeds: η and the stalk layers on the belt."""
    mod = test.modulus_check
    if not modulus_check_applies(test):
        return None
    base = [r for r in main if r["labels"]["condition"] == mod.condition]
    stiff = [r for r in checks if r["labels"].get("check") == "modulus"]
    eta = effect(_by_seed(stiff), _by_seed(base))
    layers = effect(_by_seed(stiff, LAYERS), _by_seed(base, LAYERS))
    complete = eta["n_pairs"] >= 2 and layers["n_pairs"] >= 2
    keep = complete and not eta["resolved"] and not layers["resolved"]
    scales = f"stalk E × {test.stalk_youngs_modulus_scale:g} → × {mod.stalk_youngs_modulus_scale:g}"
    if not complete:
        line = f"modulus check incomplete ({scales}): fewer than two paired runs"
    else:
        line = (f"{scales}: η {_interval(eta)}, stalk layers {_interval(layers, 'layers', '+.3f')}"
                + ("; both inside their intervals: the reduction is kept" if keep else
                   "; THE REDUCTION CHANGES THE RESULT: run at the stiffer modulus"))
    return {"condition": mod.condition, "reduced_scale": test.stalk_youngs_modulus_scale,
            "stiff_scale": mod.stalk_youngs_modulus_scale, "eta_difference": eta,
            "layers_difference": layers, "stiff": _mean_ci(_by_seed(stiff)),
            "n_failed": sum(1 for r in stiff if r.get("status") != "ok"),
            "complete": complete, "reduction_kept": keep, "line": line}


def report_rows(summary: dict) -> dict[str, Any]:
    """Report lines: the sensitivity table and the modulus check, or why they are absent."""
    rows: dict[str, Any] = {}
    if (summary.get("layer_response") or {}).get("line"):
        rows["η against the stalk layer density (all runs)"] = summary["layer_response"]["line"]
    sens = summary.get("sensitivity")
    if sens:
        ref = sens["reference"]
        table = {"case's parameters": f"η {ref['mean']:.2f} % (n = {ref['n']})"}
        for v in sens["variants"]:
            table[v["name"]] = (f"η {v['mean']:.2f} % (n = {v['n']}); − case: "
                                f"{_interval(v['difference'])}"
                                + ("" if v["moves"] else " — inside its noise"))
        table["verdict"] = sens["line"]
        rows[f"sensitivity at {sens['condition']} (wrong parameters)"] = table
    elif summary.get("quick"):
        rows["sensitivity"] = "not run in quick mode (full mode: cotcal run spread)"
    mod = summary.get("modulus_check")
    if mod:
        rows[f"stalk modulus check at {mod['condition']}"] = mod["line"]
    alt = summary.get("second_value")
    if alt:
        table = {"case's value": f"η {alt['reference']['mean']:.2f} % (n = "
                                 f"{alt['reference']['n']})"}
        for v in alt["variants"]:
            table[f"{v['name']}: {v['description']}"] = (
                f"η {v['mean']:.2f} % (n = {v['n']}); − case: {_interval(v['difference'])}")
        table["verdict"] = alt["line"]
        rows[f"most influential other unknown at a second value ({alt['condition']})"] = table
    return rows


def print_lines(summary: dict, echo) -> None:
    if (summary.get("layer_response") or {}).get("slope_pct_per_layer") is not None:
        echo(f"  layers: {summary['layer_response']['line']}")
    for key in ("sensitivity", "modulus_check", "second_value"):
        if summary.get(key):
            echo(f"  {key.replace('_', ' ')}: {summary[key]['line']}")
