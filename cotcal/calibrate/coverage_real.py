"""The real tier of the coverage harness (issue #23): LIGGGHTS twins at truths drawn at random.

The fast tier (:mod:`cotcal.calibrate.coverage`) measures the strategy's statistics on synthetic
surfaces; this tier measures them on the real heap. Each twin is one ``cotcal twin repose``
(:func:`cotcal.calibrate.twin.run_twin`): its truth is drawn uniformly from the case's factor box
(free factors only, in the order of :data:`FACTORS`, one ``numpy.random.default_rng(truth_seed)``
stream, 4 decimals), so twin ``i`` of a 10-twin tier is twin ``i`` of a 4-twin tier; its campaign
seed is ``i % 10``.

Resumable: twin ``i`` is done iff ``OUT/twin<i>.json`` exists (its record: truth, exit code, wall
and CPU time, the twin's summary or the reason it was refused); a rerun skips it after checking
that its truth is the one drawn. An interrupted twin resumes from its own finished runs.
"""

from __future__ import annotations

import csv
import json
import math
import resource
import time
from pathlib import Path

import numpy as np

from cotcal.calibrate.coverage import binomial_interval
from cotcal.calibrate.evaluator import FACTORS
from cotcal.errors import ConfigError
from cotcal.workspace import write_json_atomic

LEVEL = 0.90  # the twin's 5–95 % range
DECIMALS = 4  # truths are drawn to 4 decimals (what the --truth override carries)
COHESION = "cohesion_energy_density"


def draw_box(bounds: dict[str, tuple[float, float]], cohesion_max: float | None = None
             ) -> dict[str, tuple[float, float]]:
    """The free factors' box the truths are drawn from; k optionally capped (a truth above the
    sinking ceiling gives no heap the calibration can use)."""
    box = {}
    for f in FACTORS:
        lo, hi = bounds[f]
        if f == COHESION and cohesion_max is not None:
            if cohesion_max <= lo:
                raise ConfigError(f"--cohesion-max {cohesion_max:g}: expected above the box's "
                                  f"lower k, {lo:g} J/m³ ([tests.repose.factors])")
            hi = min(hi, cohesion_max)
        if hi > lo:
            box[f] = (lo, hi)
    if not box:
        raise ConfigError("[tests.repose.factors]: every factor is fixed (LOW = HIGH), so there is "
                          "no truth to draw; give at least one factor a range")
    return box


def draw_truths(box: dict[str, tuple[float, float]], n: int, seed: int) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    return [{f: round(float(rng.uniform(*b)), DECIMALS) for f, b in box.items()} for _ in range(n)]


def truth_overrides(truth: dict[str, float], material: str) -> list[str]:
    return [f"pairs.{material}-{material}.{f}={v!r}" for f, v in truth.items()]


def _cpu_s() -> float:
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run_one(case_file: Path, overrides: list[str], index: int, truth: dict[str, float], material: str,
            out: Path, settings, executor, *, max_runs: int | None, progress: bool) -> dict:
    """Twin ``index`` (campaign seed ``index % 10``) in ``out/twin<index>``; its record."""
    from cotcal.calibrate.twin import run_twin

    start, cpu0 = time.monotonic(), _cpu_s()
    record = {"i": index, "seed": index % 10, "truth": truth}
    try:
        summary = run_twin(case_file, overrides, truth_overrides(truth, material),
                           out / f"twin{index}", settings, executor, seed=index % 10,
                           max_runs=max_runs, progress=progress)
        record |= {"rc": 0 if summary["verdict"] == "pass" else 1, "summary": summary,
                   "verdict": summary["verdict"]}
    except ConfigError as err:  # e.g. "no usable target": the truth builds no heap
        record |= {"rc": err.exit_code, "refused": str(err), "verdict": "refused"}
    record |= {"wall_s": round(time.monotonic() - start, 1), "cpu_s": round(_cpu_s() - cpu0, 1)}
    write_json_atomic(out / f"twin{index}.json", record)
    return record


def load_record(out: Path, index: int, truth: dict[str, float]) -> dict | None:
    path = out / f"twin{index}.json"
    if not path.exists():
        return None
    record = json.loads(path.read_text())
    drawn = {f: round(float(v), DECIMALS) for f, v in record.get("truth", {}).items()}
    if drawn != truth:
        raise ConfigError(f"{path}: its truth {drawn} is not twin {index}'s draw {truth}; this "
                          "directory holds another tier (other case, --truth-seed or "
                          "--cohesion-max): use another --out")
    if "summary" not in record and "refused" not in record:  # the first scripts kept stderr only
        record |= {"refused": record.get("stderr", "").strip().removeprefix("error: "),
                   "verdict": "refused"}
    return record


def twin_row(record: dict) -> dict:
    """One twin's line of the table: truth, verdict, status, runs, wall, per factor the range."""
    summary = record.get("summary") or {}
    cal = summary.get("calibration") or {}
    target = summary.get("target") or {}
    factors = {}
    for f in record["truth"]:
        row = (summary.get("factors") or {}).get(f) or {}
        factors[f] = {"truth": record["truth"][f], "range": row.get("range"),
                      "fraction_of_box": row.get("range_fraction_of_box"),
                      "identified": row.get("identified"), "inside": bool(row.get("inside")),
                      "verdict": row.get("verdict", "refused")}
    return {"index": record["i"], "seed": record.get("seed", record["i"] % 10),
            "truth": record["truth"], "verdict": record.get("verdict") or summary.get("verdict"),
            "status": cal.get("status", "refused"), "refused": record.get("refused"),
            "target_deg": target.get("mean"), "target_runs": target.get("replicates"),
            "calibration_runs": (cal.get("runs") or {}).get("total"),
            "wall_s": record.get("wall_s"), "cpu_s": record.get("cpu_s"), "factors": factors,
            "warnings": summary.get("warnings", [])}


def coverage_rows(rows: list[dict]) -> dict:
    """Per drawn factor: truths inside the 90 % range over the twins that calibrated (a refused
    twin, no usable target, has no range and is left out, and counted), with the 95 %
    Clopper–Pearson interval; and the same over the ranges labelled identified."""
    used = [r for r in rows if not r["refused"]]
    table = {}
    for f in (rows[0]["truth"] if rows else {}):
        k = sum(r["factors"][f]["inside"] for r in used)
        ident = [r for r in used if r["factors"][f]["identified"]]
        k_ident = sum(r["factors"][f]["inside"] for r in ident)
        table[f] = {"inside": k, "n": len(used), "coverage": k / len(used) if used else math.nan,
                    "ci95": binomial_interval(k, len(used)),
                    "identified": len(ident), "inside_identified": k_ident,
                    "ci95_identified": binomial_interval(k_ident, len(ident))}
    return table


def run_real_coverage(case_file: Path, overrides: list[str], n_twins: int, truth_seed: int, out: Path,
                      settings, executor, *, cohesion_max: float | None = None,
                      max_runs: int | None = None, progress=None, twin_progress: bool = False) -> dict:
    """Run (or resume) ``n_twins`` twins; write OUT/coverage-real.{json,csv,md}; the result."""
    from cotcal.calibrate.twin import check_truth
    from cotcal.config import case_path
    from cotcal.vtests import repose

    base, *_ = check_truth(case_file, list(overrides), None)
    test = repose.test_config(base)
    bounds = {f: tuple(float(v) for v in getattr(test.factors, f)) for f in FACTORS}
    box = draw_box(bounds, cohesion_max)
    truths = draw_truths(box, n_twins, truth_seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records = []
    for i, truth in enumerate(truths):
        record = load_record(out, i, truth)
        resumed = record is not None
        if record is None:
            record = run_one(Path(case_file), list(overrides), i, truth, test.material, out, settings,
                             executor, max_runs=max_runs, progress=twin_progress)
        records.append(record)
        if progress:
            progress(twin_row(record), resumed)
    rows = [twin_row(r) for r in records]
    result = {"kind": "coverage_real", "case": case_path(base), "case_name": base.case.name,
              "level": LEVEL, "range": "5–95 % credible range (cotcal twin)",
              "truth_seed": truth_seed, "draw_box": box, "cohesion_max": cohesion_max,
              "n_twins": len(rows), "refused": sum(bool(r["refused"]) for r in rows),
              "verdicts": _count(r["verdict"] for r in rows),
              "statuses": _count(r["status"] for r in rows),
              "coverage": coverage_rows(rows),
              "wall_s": round(sum(r["wall_s"] or 0 for r in rows), 1),
              "cpu_s": round(sum(r["cpu_s"] or 0 for r in rows), 1) if all(
                  r["cpu_s"] is not None for r in rows) else None,
              "twins": rows}
    write_json_atomic(out / "coverage-real.json", result)
    write_csv(rows, out / "coverage-real.csv")
    (out / "coverage-real.md").write_text(markdown(result))
    return result


def _count(values) -> dict[str, int]:
    counts: dict[str, int] = {}
    for v in values:
        counts[str(v)] = counts.get(str(v), 0) + 1
    return counts


def write_csv(rows: list[dict], path: Path) -> None:
    """One line per twin and factor."""
    fields = ["twin", "seed", "factor", "truth", "range_low", "range_high", "fraction_of_box",
              "identified", "inside", "factor_verdict", "verdict", "status", "target_deg",
              "target_runs", "calibration_runs", "wall_s", "cpu_s"]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fields)
        writer.writeheader()
        for r in rows:
            for f, fr in r["factors"].items():
                lo, hi = fr["range"] or (None, None)
                writer.writerow({"twin": r["index"], "seed": r["seed"], "factor": f, "truth": fr["truth"],
                                 "range_low": lo, "range_high": hi,
                                 "fraction_of_box": fr["fraction_of_box"], "identified": fr["identified"],
                                 "inside": fr["inside"], "factor_verdict": fr["verdict"],
                                 "verdict": r["verdict"], "status": r["status"],
                                 "target_deg": r["target_deg"], "target_runs": r["target_runs"],
                                 "calibration_runs": r["calibration_runs"], "wall_s": r["wall_s"],
                                 "cpu_s": r["cpu_s"]})


def _g(v, digits: int = 4) -> str:
    return "–" if v is None else f"{v:.{digits}g}"


#: Short names for the table's columns.
SYMBOL = {"restitution": "e", "rolling_friction": "μr", "static_friction": "μs",
          "cohesion_energy_density": "k"}


def markdown(result: dict) -> str:
    """The README's rows: one line per twin, then per-factor coverage."""
    factors = list(result["coverage"])
    lines = ["| twin (seed) | truth | verdict | status | " + " | ".join(
        f"{SYMBOL.get(f, f)}: 90 % range (share of box), holds" for f in factors)
        + " | runs (target + calibration) | wall / CPU s |",
        "|" + "---|" * (6 + len(factors))]
    for r in result["twins"]:
        cells = []
        for f in factors:
            fr = r["factors"][f]
            if not fr["range"]:
                cells.append("none")
                continue
            frac = fr["fraction_of_box"]
            cells.append(f"{_g(fr['range'][0])}–{_g(fr['range'][1])} "
                         f"({'–' if frac is None else f'{frac:.0%}'}"
                         f"{'' if fr['identified'] else ', not identified'}), "
                         f"{'yes' if fr['inside'] else '**no**'}")
        truth = ", ".join(f"{SYMBOL.get(f, f)} {_g(v)}" for f, v in r["truth"].items())
        runs = "–" if r["refused"] else f"{r['target_runs']} + {r['calibration_runs']}"
        lines.append(f"| {r['index']} ({r['seed']}) | {truth} | {r['verdict']} | {r['status']} | "
                     + " | ".join(cells) + f" | {runs} | {_g(r['wall_s'], 5)} / {_g(r['cpu_s'], 5)} |")
    lines += ["", "| factor | truths inside the 90 % range (95 % CI) | identified ranges holding the truth |",
              "|---|---|---|"]
    for f, c in result["coverage"].items():
        lo, hi = c["ci95"]
        ident = (f"{c['inside_identified']}/{c['identified']}" if c["identified"] else "0/0")
        lines.append(f"| {f} | {c['inside']}/{c['n']} = {c['coverage']:.0%} ({lo:.0%}–{hi:.0%}) | {ident} |"
                     if c["n"] else f"| {f} | 0/0 | – |")
    return "\n".join(lines) + "\n"
