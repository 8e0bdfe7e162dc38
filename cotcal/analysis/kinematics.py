"""Kinematic responses from trajectories of a single particle (arrays in, numbers out)."""

from __future__ import annotations

import numpy as np

from cotcal.errors import MeasurementError


def contact_intervals(gap: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, end) where ``gap`` < 0 (the particle overlaps the wall).

    gap : (n,) float, m — distance of the particle's lowest point above the wall surface.
    """
    touching = np.asarray(gap) < 0.0
    edges = np.diff(touching.astype(np.int8))
    starts = list(np.flatnonzero(edges == 1) + 1)
    ends = list(np.flatnonzero(edges == -1) + 1)
    if touching[0]:
        starts.insert(0, 0)
    if touching[-1]:
        ends.append(len(touching))
    return list(zip(starts, ends, strict=True))


def rebound_height(t: np.ndarray, gap: np.ndarray) -> float:
    """Maximum height of the particle bottom between the first and the second impact, m.

    t : (n,) float, s;  gap : (n,) float, m (bottom of the sphere above the plate surface).
    Raises MeasurementError if the particle never hits the plate or never leaves it.
    """
    t = np.asarray(t)
    gap = np.asarray(gap)
    intervals = contact_intervals(gap)
    if not intervals:
        raise MeasurementError("the particle never touched the plate; run longer or drop lower")
    first_end = intervals[0][1]
    if first_end >= len(gap):
        raise MeasurementError(
            f"the particle stayed on the plate after the impact at t = {t[intervals[0][0]]:.4f} s "
            "(no rebound)"
        )
    next_start = intervals[1][0] if len(intervals) > 1 else len(gap)
    flight = gap[first_end:next_start]
    peak = int(np.argmax(flight))
    if len(intervals) == 1 and peak == len(flight) - 1:
        raise MeasurementError("the rebound had not peaked when the run ended; run longer")
    return float(flight[peak])


def impact_velocity_ratio(gap: np.ndarray, vz: np.ndarray) -> float:
    """|v_out / v_in| of the first impact: normal velocity just after / just before contact.

    Exact for the restitution coefficient only without gravity (free flight at constant speed).
    """
    intervals = contact_intervals(np.asarray(gap))
    if not intervals:
        raise MeasurementError("the particle never touched the plate")
    start, end = intervals[0]
    if start == 0 or end >= len(gap):
        raise MeasurementError("the impact is not complete inside the recorded trajectory")
    v_in = float(vz[start - 1])
    v_out = float(vz[end])
    if v_in >= 0:
        raise MeasurementError("the particle was not moving towards the plate before contact")
    return abs(v_out / v_in)


def peak_overlap(gap: np.ndarray) -> float:
    """Largest overlap with the wall (m), ≥ 0."""
    return float(max(0.0, -np.min(gap)))
