"""Measurement of one finished repose run: the heap on the plate, its angle, particles lost, sunk
or left in the funnel (the responses listed in :mod:`cotcal.vtests.repose`).

Pure over the run's files (``log.liggghts``, ``final.dump``); the log is parsed once, by the
runner, and handed in when available.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cotcal.analysis.clusters import heap_cluster, max_pair_overlap  # noqa: F401 - also used by tests
from cotcal.errors import MeasurementError, ParseError
from cotcal.parsers.log import LogData

#: A particle faster than this (m/s) at any thermo output means the contacts blew apart.
BLOWUP_SPEED = 20.0


def _status(log_text: str) -> tuple[int | None, dict[str, float]]:
    inserted, status = None, {}
    for line in [line for line in log_text.splitlines() if line.startswith("COTCAL_")]:
        if line.startswith("COTCAL_INSERTED"):
            inserted = int(float(line.split()[1]))
        elif line.startswith("COTCAL_STATUS"):
            parts = line.split()[1:]
            status = {parts[i]: float(parts[i + 1]) for i in range(0, len(parts) - 1, 2)}
    return inserted, status


def _peak_speed(log: LogData) -> float:
    """The largest ``vmax`` of all thermo runs (0 if none): one reduction over the ~60 runs of a
    settle loop; the run-by-run maximum where a NaN makes the two differ."""
    speeds = [run["vmax"] for run in log.runs if "vmax" in run and len(run["vmax"])]
    if not speeds:
        return 0.0
    flat = np.concatenate(speeds)
    if not np.isnan(flat).any():
        return float(flat.max())
    return max(float(np.nanmax(v)) for v in speeds)


def _discharge(log: LogData, inserted: int, settings: dict, warnings: list[str]) -> dict:
    """The funnel's discharge from the deck's count column ``v_nfunnel`` (LIGGGHTS heads it
    ``nfunnel``), every thermo row from the insertion on."""
    from cotcal.analysis.discharge import funnel_discharge

    runs = [r for r in log.runs if "nfunnel" in r and len(r["nfunnel"])]
    if not runs:
        raise ParseError("the log has no nfunnel column (discharge_interval is set, so the deck "
                         "should print it)")
    steps = np.concatenate([r["Step"] for r in runs])
    left = np.concatenate([r["nfunnel"] for r in runs])
    atoms = np.concatenate([r["Atoms"] for r in runs])
    # from the insertion on (before it the count is 0); a chunk's first row repeats a step
    keep = np.r_[True, np.diff(steps) > 0] & (atoms >= inserted)
    out = funnel_discharge(steps[keep] * float(settings["dt"]), left[keep], inserted,
                           float(settings["sample_mass_g"]))
    if not math.isfinite(out["discharge_time_s"]):
        warnings.append(f"the funnel never drained to 5 %: {int(left[-1])} of {inserted} "
                        "particles are still above the outlet at the end")
    return out


def measure(run_dir: Path, options: dict, log: LogData | None = None) -> tuple[dict[str, float], list[str]]:
    """Responses of one finished repose run (see the module docstring)."""
    from cotcal.analysis.heap import repose_angle
    from cotcal.analysis.heap_audit import draw_repose_audit
    from cotcal.parsers.dump import read_last_frame, require_columns
    from cotcal.parsers.log import read_log

    run_dir = Path(run_dir)
    if log is None:  # measured on its own (cotcal measure); the runner hands its parse on
        log = read_log(run_dir / "log.liggghts")
    inserted, status = _status(log.text)
    expected = int(options["n_particles"])
    if inserted is None or not status:
        raise ParseError(f"{run_dir}/log.liggghts: no COTCAL_INSERTED/COTCAL_STATUS line")
    if inserted < expected:
        raise MeasurementError(
            f"only {inserted} of {expected} particles were inserted (region too small, or "
            "pour_interval too short for the previous particle to leave the insertion region)")
    # thermo column of c_vmax is "vmax"; an empty domain reports -1e20
    peak = _peak_speed(log)
    atoms = int(status.get("atoms", -1))
    if atoms < inserted:
        raise MeasurementError(
            f"{inserted - atoms} of {inserted} particles were lost (left the domain; LIGGGHTS "
            f"deletes them silently); peak speed {peak:.2f} m/s — contacts blew apart or a "
            "particle left the plate")
    if peak > BLOWUP_SPEED:
        raise MeasurementError(f"a particle reached {peak:.1f} m/s: the contacts blew apart")
    snap, warnings = read_last_frame(run_dir / "final.dump")
    require_columns(snap, ("x", "y", "z", "radius"))
    x, y, z, r = (np.asarray(snap.data[k], float) for k in ("x", "y", "z", "radius"))
    if len(x) != atoms:
        raise MeasurementError(f"final.dump holds {len(x)} particles, the log says {atoms}")
    outlet_z = float(options["outlet_z"])
    in_funnel = z > outlet_z - r
    on_plate = ~in_funnel
    relative, of_smaller = max_pair_overlap(x, y, z, r)
    wall_sink = float(np.max((r - z) / r)) if len(z) else 0.0
    limit = float(options.get("max_overlap_ratio", 0.3))
    if relative > limit or wall_sink > limit:
        raise MeasurementError(
            f"spheres sank into each other: deepest contact δ/(r_i+r_j) = {relative:.2f} "
            f"({of_smaller:.2f} of the smaller radius), plate δ/R = {wall_sink:.2f}, above "
            f"max_overlap_ratio = {limit:g}: cohesion too strong for this stiffness")
    if relative > float(options.get("soft_overlap_ratio", 0.2)):
        warnings.append(f"deep contacts: δ/(r_i+r_j) = {relative:.2f} in the settled heap, above "
                        f"the soft ceiling {options.get('soft_overlap_ratio', 0.2):g}")
    responses: dict[str, float] = {
        "retained_in_funnel": int(in_funnel.sum()), "n_on_plate": int(on_plate.sum()),
        "n_inserted": inserted, "mass_g": float(np.sum(snap.data["mass"])) * 1e3
        if "mass" in snap.data else math.nan,
        "settle_time_s": status.get("time", math.nan),
        "final_vmax": status.get("vmax", math.nan), "peak_speed": peak,
        "max_overlap_ratio": relative, "max_overlap_of_smaller": of_smaller,
    }
    settled = status.get("streak", 0) >= int(options["hold_chunks"])
    responses["settled"] = int(settled)
    if not settled:
        warnings.append(f"not settled within max_time: fastest particle "
                        f"{status.get('vmax', math.nan):.3g} m/s at t = {status.get('time', 0):.2f} s")
    if in_funnel.any():
        warnings.append(f"{int(in_funnel.sum())} of {inserted} particles stayed in the funnel "
                        "(arching at the outlet)")
    if on_plate.sum() == 0:
        raise MeasurementError("every particle stayed in the funnel: no heap formed")
    px, py, pz, pr = x[on_plate], y[on_plate], z[on_plate], r[on_plate]
    heap = heap_cluster(px, py, pz, pr)
    hx, hy, hz, hr = px[heap], py[heap], pz[heap], pr[heap]
    # a pile needs a second layer: some sphere resting on others, its bottom clear of the plate
    layered = bool(np.any(hz - hr > 0.5 * hr))
    responses.update({"n_heap": int(heap.sum()), "n_scattered": int((~heap).sum()),
                      "heap_formed": int(layered)})
    try:
        result = repose_angle(hx, hy, hz, hr, base_z=0.0, n_views=int(options["n_views"]),
                              flank=tuple(options["flank"]))
    except MeasurementError:
        if layered:
            raise
        result = None
    if layered:
        flanks = [v[side] for v in result.per_view for side in ("left_deg", "right_deg")]
        flanks = [f for f in flanks if math.isfinite(f)]
        responses.update({
            "repose_angle_deg": result.angle_deg, "left_deg": result.left_deg,
            "right_deg": result.right_deg,
            "view_sd_deg": float(np.std(flanks, ddof=1)) if len(flanks) > 1 else math.nan,
            "heap_height_mm": result.apex_height * 1e3,
            "silhouette_angle_deg": result.angle_deg,
        })
        for view in result.per_view:
            tag = f"{view['azimuth_deg']:g}"
            responses[f"view{tag}_left_deg"] = view["left_deg"]
            responses[f"view{tag}_right_deg"] = view["right_deg"]
        warnings += result.warnings
        title = (f"angle {result.angle_deg:.1f}° (left {result.left_deg:.1f}, right "
                 f"{result.right_deg:.1f}); heap {int(heap.sum())}, scattered "
                 f"{int((~heap).sum())}, in funnel {int(in_funnel.sum())}")
    else:
        # Like the paper's Tables 6 and 8 (0° where no pile formed): a single layer has no flank;
        # its silhouette is a row of sphere outlines, whose "angle" is kept for reference only.
        silhouette = result.angle_deg if result is not None else math.nan
        responses.update({"repose_angle_deg": 0.0, "left_deg": 0.0, "right_deg": 0.0,
                          "view_sd_deg": 0.0,
                          "heap_height_mm": float(np.max(hz + hr)) * 1e3,
                          "silhouette_angle_deg": silhouette})
        warnings.append(f"no pile formed: the {int(heap.sum())} spheres of the largest cluster "
                        f"lie in one layer ({int((~heap).sum())} scattered); angle recorded as 0° "
                        f"(silhouette of the outlines: {silhouette:.1f}°)")
        title = (f"no pile (single layer): angle recorded as 0°, outline silhouette "
                 f"{silhouette:.1f}°; heap {int(heap.sum())}, scattered {int((~heap).sum())}")
    if options.get("discharge"):
        responses.update(_discharge(log, inserted, options["discharge"], warnings))
    if options.get("audit", True) and result is not None:
        draw_repose_audit(result, run_dir / "audit.png", title=title)
    return responses, warnings
