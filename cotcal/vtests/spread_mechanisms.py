"""The spread machine's two mechanisms, each checked on its own from the campaign's runs:

- **frequency → discharge**: at each baffle angle, the simulated discharge rate at the two
  frequencies (means, 95 % intervals, n) beside a point-mass vibratory-conveying estimate
  (:mod:`cotcal.analysis.conveying`: speed and regime) for the same amplitude, frequency and
  stroke; a machine whose discharge comes from the vibration conveys faster where the estimate
  does, a throttle that ignores the vibration does not;
- **baffle → discharge / deposit**: at each frequency, the discharge rate and the stalk layer
  density on the belt at the two baffle angles, beside the opening under the baffle that the
  angle gives (its geometry, :func:`opening`).
"""

from __future__ import annotations

import math
from typing import Any

from cotcal.analysis.conveying import conveying_estimate
from cotcal.config import SpreadCondition, SpreadTest
from cotcal.stats.effects import t_interval

RATE = "discharge_rate_kg_s"
LAYERS = "belt_layers_weighted"


def opening(test: SpreadTest, condition: SpreadCondition) -> float | None:
    """Gap under the throttling baffle's lower edge at the condition's angle, m (None without
    one; the vertical metering gate's gap does not depend on the angle)."""
    if test.gate_length > 0:
        return test.gate_hinge_height - test.gate_length * math.sin(
            math.radians(condition.baffle_angle_deg))
    return test.gate_gap or None


def _stats(results: list[dict], name: str, key: str) -> dict[str, Any]:
    vals = [r["responses"][key] for r in results if r["labels"]["condition"] == name
            and r.get("status") == "ok" and isinstance(r["responses"].get(key), (int, float))
            and math.isfinite(r["responses"][key])]
    mean = sum(vals) / len(vals) if vals else math.nan
    ci = list(t_interval(vals)) if len(vals) > 1 else [math.nan, math.nan]
    return {"n": len(vals), "mean": mean, "ci95": ci}


def _pairs(test: SpreadTest, vary: str) -> list[tuple[SpreadCondition, SpreadCondition]]:
    """Condition pairs that differ only in ``vary`` (frequency | baffle), low value first."""
    out = []
    conds = list(test.conditions)
    for i, a in enumerate(conds):
        for b in conds[i + 1:]:
            same_f = a.frequency_hz == b.frequency_hz
            same_b = a.baffle_angle_deg == b.baffle_angle_deg
            if vary == "frequency" and same_b and not same_f:
                out.append(tuple(sorted((a, b), key=lambda c: c.frequency_hz)))
            if vary == "baffle" and same_f and not same_b:
                out.append(tuple(sorted((a, b), key=lambda c: c.baffle_angle_deg)))
    return out


def frequency_check(test: SpreadTest, results: list[dict], friction: float) -> list[dict]:
    """Discharge rate against frequency at each fixed baffle angle, beside the point-mass
    conveying estimate (friction: the stalk–wall static friction)."""
    out = []
    for low, high in _pairs(test, "frequency"):
        rows = {}
        for c in (low, high):
            est = conveying_estimate(c.frequency_hz, test.vibration_amplitude,
                                     test.vibration_angle_deg, friction)
            rows[c.name] = {"frequency_hz": c.frequency_hz,
                            "discharge_rate_kg_s": _stats(results, c.name, RATE),
                            "belt_layers": _stats(results, c.name, LAYERS),
                            "point_mass": est.to_dict()}
        sim = rows[high.name]["discharge_rate_kg_s"]["mean"] / \
            rows[low.name]["discharge_rate_kg_s"]["mean"] \
            if rows[low.name]["discharge_rate_kg_s"]["n"] else math.nan
        est_ratio = rows[high.name]["point_mass"]["velocity_m_s"] / \
            rows[low.name]["point_mass"]["velocity_m_s"]
        out.append({"baffle_deg": low.baffle_angle_deg, "conditions": rows,
                    "simulated_rate_ratio": sim, "point_mass_speed_ratio": est_ratio,
                    "line": (f"baffle {low.baffle_angle_deg:g}°: discharge "
                             f"{_fmt(rows[low.name])} at {low.frequency_hz:g} Hz → "
                             f"{_fmt(rows[high.name])} at {high.frequency_hz:g} Hz (× {sim:.2f}); "
                             f"point mass {rows[low.name]['point_mass']['velocity_m_s']:.3f} → "
                             f"{rows[high.name]['point_mass']['velocity_m_s']:.3f} m/s "
                             f"(× {est_ratio:.2f}; Γv "
                             f"{rows[low.name]['point_mass']['throw_number']:.2f} / "
                             f"{rows[high.name]['point_mass']['throw_number']:.2f}: "
                             f"{rows[low.name]['point_mass']['regime']} / "
                             f"{rows[high.name]['point_mass']['regime']})")})
    return out


def baffle_check(test: SpreadTest, results: list[dict]) -> list[dict]:
    """Discharge rate and belt layer density against baffle angle at each fixed frequency,
    beside the opening the angle gives."""
    out = []
    for low, high in _pairs(test, "baffle"):
        rows = {c.name: {"baffle_deg": c.baffle_angle_deg, "opening_m": opening(test, c),
                         "discharge_rate_kg_s": _stats(results, c.name, RATE),
                         "belt_layers": _stats(results, c.name, LAYERS)} for c in (low, high)}
        gap_lo, gap_hi = rows[low.name]["opening_m"], rows[high.name]["opening_m"]
        lo_rate = rows[low.name]["discharge_rate_kg_s"]["mean"]
        sim = rows[high.name]["discharge_rate_kg_s"]["mean"] / lo_rate if lo_rate else math.nan
        geo = gap_hi / gap_lo if gap_lo and gap_hi else math.nan
        out.append({"frequency_hz": low.frequency_hz, "conditions": rows,
                    "simulated_rate_ratio": sim, "opening_ratio": geo,
                    "line": (f"{low.frequency_hz:g} Hz: baffle {low.baffle_angle_deg:g}° → "
                             f"{high.baffle_angle_deg:g}°: opening "
                             + (f"{gap_lo * 1e3:.0f} → {gap_hi * 1e3:.0f} mm (× {geo:.2f})"
                                if math.isfinite(geo) else "unchanged (no throttling baffle)")
                             + f"; discharge {_fmt(rows[low.name])} → {_fmt(rows[high.name])} "
                             f"(× {sim:.2f}); stalk layers "
                             f"{rows[low.name]['belt_layers']['mean']:.2f} → "
                             f"{rows[high.name]['belt_layers']['mean']:.2f}")})
    return out


def _fmt(row: dict) -> str:
    s = row["discharge_rate_kg_s"]
    lo, hi = s["ci95"]
    ci = f" (95 % CI {lo:.3f} … {hi:.3f})" if math.isfinite(lo) else ""
    return f"{s['mean']:.3f} kg/s{ci}, n = {s['n']}"


def mechanisms(test: SpreadTest, results: list[dict], friction: float) -> dict[str, Any]:
    main = [r for r in results if not r["labels"].get("check")]
    return {"frequency": frequency_check(test, main, friction),
            "baffle": baffle_check(test, main),
            "stalk_wall_friction": friction}
