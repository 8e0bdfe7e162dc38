"""`cotcal report CAMPAIGN_DIR`: report.md, report.html and material-card.json from a campaign.

Every number in the report is read from the campaign's own files (each stage's summary.json);
the paper's values come from the case's ``[reference]`` table, with their source.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

from cotcal import __version__
from cotcal.config import Case, case_hash
from cotcal.workspace import write_json_atomic, write_text_atomic

SWEEP_STAGES = ("drop", "incline", "roll")
UNITS = {"restitution": "—", "static_friction": "—", "rolling_friction": "—",
         "cohesion_energy_density": "J/m³"}


def _load(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _label(key: Any) -> str:
    """A JSON key as words: ``favourable_max_deg`` → ``favourable max [°]``."""
    text = str(key)
    for suffix, unit in (("_deg", " [°]"), ("_pct", " [%]"), ("_j_m3", " [J/m³]"), ("_s", " [s]")):
        if text.lower().endswith(suffix):
            text = text[: -len(suffix)] + unit
            break
    return text.replace("_", " ").replace("pct of target", "% of target")


def _fmt_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    return _fmt(value)


def _fmt_list(value: list | tuple) -> str:
    if len(value) == 2 and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        return f"{_fmt(value[0])} … {_fmt(value[1])}"  # an interval / range
    return ", ".join(_fmt_value(v) for v in value)


def _fmt_value(value: Any) -> str:
    """Plain-text cell (report.md): dicts as one readable `key: value` line each, joined by `; `,
    nested dicts in parentheses, 2-number lists as ranges."""
    if isinstance(value, dict):
        if not value:
            return "—"
        return "; ".join(f"{_label(k)}: " + (f"({_fmt_value(v)})" if isinstance(v, dict) else _fmt_value(v))
                         for k, v in value.items())
    if isinstance(value, list | tuple):
        return _fmt_list(value)
    return _fmt_scalar(value)


def _html_cell(value: Any) -> str:
    """HTML cell: dicts as a small two-column table of their own (recursively), never raw JSON."""
    if isinstance(value, dict) and value:
        rows = "".join(f"<tr><th>{html.escape(_label(k))}</th><td>{_html_cell(v)}</td></tr>"
                       for k, v in value.items())
        return f"<table class=inner>{rows}</table>"
    return html.escape(_fmt_value(value))


#: Stage statuses that mean "the result met its target"; every other status is a miss
#: (``verified_mean_only``: sequential campaigns made before the line verification).
MET = {"ok", "verified", "verified_mean_only"}


def headline(stage: str, summary: dict) -> tuple[bool, str]:
    """(met, one line) for the top of the report: a miss says so in words, with its numbers."""
    status = summary.get("status", "?")
    met = status in MET
    line = f"{stage}: {'met' if met else 'MISS'} (status {status})"
    ver = summary.get("verification") or {}
    if stage.startswith("repose") and ver.get("mean_deg") is not None:
        ci = ver.get("ci_deg") or [math.nan, math.nan]
        line += (f" — verification {_fmt(ver['mean_deg'])}° (95 % CI {_fmt(ci[0])} … {_fmt(ci[1])}°, "
                 f"n = {ver.get('n_ok', ver.get('n', '?'))}) is {_fmt(ver.get('rel_error_pct'), 3)} % from "
                 f"the target {_fmt(summary.get('target_deg'))}° (tolerance {_fmt(ver.get('tolerance_pct'))} %)")
        if not met and summary.get("calibrated"):
            line += "; the material card marks these values as not verified"
    ident = summary.get("identification")
    if ident:  # the spread protocol: what was identified, what was predicted
        line += f" — {ident['line']}"
        if summary.get("predicted_conditions") and not ident.get("skipped"):
            line += (f"; predicted (never refitted): "
                     f"{', '.join(summary['predicted_conditions'])}")
    if (summary.get("validation") or {}).get("line"):  # the spread validation's verdict
        line += f" — {summary['validation']['line']}"
    if summary.get("message") and not met:
        line += f" — {summary['message']}"
    if status == "verified_mean_only":
        line += " (provisional: the mean is within tolerance, its interval is not)"
    return met, line


def _runs_line(runs: dict) -> str:
    line = f"{runs.get('total', 0)} simulations ({runs.get('failed', 0)} failed"
    if runs.get("reused"):
        line += f", {runs['reused']} reused"
    line += ")"
    if runs.get("liggghts_wall_s") is not None:
        line += f", {runs['liggghts_wall_s']:.1f} s of LIGGGHTS wall time"
    return line


def stage_summaries(campaign: Path) -> dict[str, dict]:
    """summary.json of every stage present in the campaign directory."""
    found = {}
    for stage in (*SWEEP_STAGES, "repose", "repose-sequential", "spread"):
        summary = _load(campaign / stage / "summary.json")
        if summary is not None:
            found[stage] = summary
    # calibrations the case declares (`cotcal calibrate case`): campaigns/<case>/<name>/
    for path in sorted(campaign.glob("*/summary.json")):
        summary = _load(path)
        if path.parent.name not in found and str((summary or {}).get("test", "")).startswith("calibration."):
            found[path.parent.name] = summary
    return found


def campaign_case_hash(case: Case, summaries: dict[str, dict]) -> str:
    """The hash of the case as the campaign ran it (with its overrides), from its summaries."""
    for summary in summaries.values():
        if summary.get("case_hash"):
            return summary["case_hash"]
    return case_hash(case)


def material_card(case: Case, summaries: dict[str, dict], liggghts_version: str = "") -> dict:
    """The calibrated LIGGGHTS parameter set: materials + pair properties, with provenance."""
    pairs: dict[str, dict] = {}
    for key, props in case.pairs.items():
        pairs[key] = {name: {"value": getattr(props, name), "unit": UNITS[name], "source": "case"}
                      for name in UNITS}
    validated_on = []
    other: dict[str, dict] = {}
    for stage, summary in summaries.items():
        if stage == "repose-sequential" and "repose" in summaries:
            # both strategies present: the card keeps the paper's; the report shows both
            validated_on.append({"test": stage, "status": summary.get("status", "?")})
            continue
        for dotted, value in summary.get("calibrated", {}).items():
            if dotted.split(".")[0] in ("materials", "tests"):  # a declared calibration's case key
                other.setdefault(dotted, {"value": value, "source": f"cotcal {stage} calibration"})
                continue
            pair, _, prop = dotted.rpartition(".")
            a, _, b = pair.partition("-")
            key = pair if pair in pairs else f"{b}-{a}"
            pairs.setdefault(key, {})[prop] = {"value": value, "unit": UNITS.get(prop, ""),
                                               "source": f"cotcal {stage} calibration"}
        validated_on.append({"test": stage, "status": summary.get("status", "?")})
    return {
        "case": case.case.name,
        "case_hash": campaign_case_hash(case, summaries),
        "cotcal_version": __version__,
        "liggghts_version": liggghts_version,
        "materials": {name: {"youngs_modulus_pa": m.youngs_modulus, "poisson_ratio": m.poisson_ratio,
                             "density_kg_m3": m.density, "shear_modulus_pa": m.shear_modulus}
                      for name, m in case.materials.items()},
        "pairs": pairs,
        **({"calibrated_case_keys": other} if other else {}),
        "validated_on": validated_on,
        "liggghts_usage": "coefficientRestitution / coefficientFriction / "
                          "coefficientRollingFriction / cohesionEnergyDensity peratomtypepair",
    }


def _sweep_rows(stage: str, summary: dict, reference: dict) -> list[list[str]]:
    rows = []
    for name, entry in summary.get("setups", {}).items():
        ref = reference.get(stage, {}).get(name, {})
        ver = entry.get("verification", {})
        calibrated = entry.get("calibrated")
        paper_value = ref.get("calibrated")
        diff = (f"{(calibrated - paper_value) / paper_value * 100:+.1f} %"
                if calibrated is not None and paper_value else "—")
        rows.append([
            name, entry.get("factor", ""), _fmt(entry.get("measured")),
            _fmt(paper_value), _fmt(calibrated), diff,
            _fmt(ver.get(entry.get("response", ""))), _fmt(ref.get("verification_error_pct")),
            _fmt(ver.get("rel_error_pct"), 3),
            _fmt(entry.get("fit", {}).get("r2"), 5),
            "yes" if entry.get("inversion", {}).get("extrapolated") else "no",
        ])
    return rows


SWEEP_HEADER = ["setup", "parameter", "measured", "paper calibrated", "cotcal calibrated",
                "difference", "cotcal verification", "paper verif. error %",
                "cotcal verif. error %", "fit R²", "extrapolated"]


def _md_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt_value(c).replace("|", "/") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _html_table(header: list[str], rows: list[list[Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{_html_cell(c)}</td>" for c in row) + "</tr>"
                   for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def build_report(case: Case, campaign: Path, liggghts_version: str = "") -> dict[str, Any]:
    """Write report.md, report.html and material-card.json into ``campaign``."""
    campaign = Path(campaign)
    summaries = stage_summaries(campaign)
    timeline = _load(campaign / "reproduce.json") or {}
    reference = {test: {setup: ref.model_dump() for setup, ref in setups.items()}
                 for test, setups in case.reference.items()}
    sections: list[dict[str, Any]] = []
    for stage in SWEEP_STAGES:
        if stage not in summaries:
            continue
        summary = summaries[stage]
        plots = [f"{stage}/{p}" for p in summary.get("plots", {}).values()]
        runs = summary.get("runs", {})
        sections.append({
            "title": f"{stage} test", "header": SWEEP_HEADER,
            "rows": _sweep_rows(stage, summary, reference), "plots": plots,
            "warnings": summary.get("warnings", []),
            "runs": _runs_line(runs),
            "extra": [f"{n}: {e['response']} vs {e['reference']['formula']}: "
                      f"{e['reference']['deviation_pct_min']:+.1f} … "
                      f"{e['reference']['deviation_pct_max']:+.1f} %"
                      for n, e in summary.get("setups", {}).items() if "reference" in e],
        })
    declared = [s for s in summaries if str(summaries[s].get("test", "")).startswith("calibration.")]
    for stage in ("repose", "repose-sequential", "spread", *declared):
        if stage in summaries:
            summary = summaries[stage]
            rows = [[str(k), v] for k, v in summary.get("report_rows", {}).items()]
            extra = []
            if (summary.get("quick") or timeline.get("quick")) and stage != "repose-sequential":
                extra.append("QUICK MODE: scaled down for a 2-core machine (fewer replicates); "
                             "`cotcal reproduce --full` (REPRODUCE=full) runs the full protocol")
                if stage == "repose":
                    extra.append(
                        f"repose in quick mode: {summary.get('replicates')} replicates per design point "
                        f"instead of the case's {case.tests.repose.replicates}: the fitted surface is "
                        "correspondingly less precise (its level to ~±2° at 20 replicates, against a "
                        "single-run scatter of ~15°), so the verification may miss ±3 %; "
                        "`cotcal calibrate repose` (~6 min) is the calibration")
                if stage == "spread":
                    extra.append(
                        "spread in quick mode: one replicate per condition has no interval, so no "
                        "effect of the bench can be resolved and the validation cannot pass "
                        "(status not_validated); `cotcal run spread` with the case's replicates "
                        "is the validation")
            title = "repose test (sequential strategy)" if stage == "repose-sequential" else f"{stage} test"
            if stage in declared:
                title = f"{summary['test']} (declared in the case; {stage}/)"
            sections.append({"title": title, "header": ["quantity", "value"],
                             "rows": rows,
                             "plots": [f"{stage}/{p}" for p in summary.get("plots", {}).values()],
                             "warnings": summary.get("warnings", []),
                             "runs": _runs_line(summary.get("runs", {})), "extra": extra})
    card = material_card(case, summaries, liggghts_version)
    write_json_atomic(campaign / "material-card.json", card)

    md = [f"# cotcal report — {case.case.name}", "",
          f"Case `{case.case.name}` (hash {card['case_hash'][:12]}), cotcal {__version__}, "
          f"{liggghts_version or 'LIGGGHTS'}. Paper values: {case.case.source}.", ""]
    results = [headline(stage, summary) for stage, summary in summaries.items()]
    misses = sum(1 for met, _ in results if not met)
    verdict = (f"{misses} of {len(results)} stages MISSED their target" if misses
               else f"all {len(results)} stages met their targets")
    md += ["## Result", "", f"**{verdict}.**", ""] + [f"- {line}" for _, line in results] + [""]
    body = [f"<h2>Result</h2><p class={'miss' if misses else 'met'}><b>{html.escape(verdict)}.</b></p><ul>"
            + "".join(f"<li class={'met' if met else 'miss'}>{html.escape(line)}</li>" for met, line in results)
            + "</ul>"]
    for section in sections:
        md += [f"## {section['title']}", "", section["runs"], "",
               _md_table(section["header"], section["rows"]), ""]
        md += [f"- {line}" for line in section["extra"]]
        md += [f"- warning: {w}" for w in section["warnings"]]
        md += [f"![{p}]({p})" for p in section["plots"]] + [""]
        body.append(
            f"<h2>{html.escape(section['title'])}</h2><p>{html.escape(section['runs'])}</p>"
            + _html_table(section["header"], section["rows"])
            + "".join(f"<p>{html.escape(x)}</p>" for x in section["extra"])
            + "".join(f"<p class=warn>warning: {html.escape(w)}</p>" for w in section["warnings"])
            + "".join(f'<img src="{html.escape(p)}" alt="{html.escape(p)}">' for p in section["plots"])
        )
    card_rows = [[pair, prop, _fmt(item["value"]), item["unit"], item["source"]]
                 for pair, props in card["pairs"].items() for prop, item in props.items()]
    md += ["## Material card", "", _md_table(["pair", "property", "value", "unit", "source"],
                                             card_rows), ""]
    body.append("<h2>Material card</h2>" + _html_table(
        ["pair", "property", "value", "unit", "source"], card_rows))
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
             "padding:4px 8px;text-align:right}th{background:#eee}img{max-width:48%;margin:4px}"
             ".warn{color:#a40}.miss{color:#b00;font-weight:bold}.met{color:#060}"
             "table.inner{margin:0;font-size:90%}table.inner th{background:#f6f6f6;text-align:left}")
    page = (f"<!doctype html><html><head><meta charset=utf-8><title>cotcal report — "
            f"{html.escape(case.case.name)}</title><style>{style}</style></head><body>"
            f"<h1>cotcal report — {html.escape(case.case.name)}</h1>"
            f"<p>{html.escape(md[2])}</p>{''.join(body)}</body></html>")
    write_text_atomic(campaign / "report.md", "\n".join(md) + "\n")
    write_text_atomic(campaign / "report.html", page)
    return {"md": campaign / "report.md", "html": campaign / "report.html",
            "card": campaign / "material-card.json", "headlines": results}
