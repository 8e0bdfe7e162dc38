"""A funnel's discharge from a count of the particles still above its outlet over time (pure
functions on arrays; the repose test's ``discharge_interval`` writes the count)."""

from __future__ import annotations

import math

import numpy as np


def crossing_time(t: np.ndarray, left: np.ndarray, level: float) -> float:
    """The first time ``left`` falls to ``level`` or below, linearly between samples; NaN if it
    never does (``t`` increasing)."""
    t, left = np.asarray(t, float), np.asarray(left, float)
    below = np.flatnonzero(left <= level)
    if below.size == 0:
        return math.nan
    k = int(below[0])
    if k == 0:
        return float(t[0])
    t0, t1, y0, y1 = t[k - 1], t[k], left[k - 1], left[k]
    return float(t0 + (y0 - level) / (y0 - y1) * (t1 - t0))


def funnel_discharge(t, left, total: int, mass_g: float) -> dict[str, float]:
    """``discharge_time_s``: until 95 % of ``total`` has left; ``discharge_rate_g_s``: the mass
    rate between 80 % and 20 % left (the steady part of the flow, as a bench's timer takes it)."""
    t95 = crossing_time(t, left, 0.05 * total)
    t80, t20 = crossing_time(t, left, 0.8 * total), crossing_time(t, left, 0.2 * total)
    rate = 0.6 * mass_g / (t20 - t80) if t20 > t80 else math.nan
    return {"discharge_time_s": t95, "discharge_rate_g_s": rate}
