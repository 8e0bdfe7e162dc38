"""repose.measure on synthetic run directories (log + final.dump written here, no LIGGGHTS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cotcal.analysis.heap import synthetic_heap
from cotcal.errors import MeasurementError
from cotcal.parsers.dump_write import snapshot_from_arrays, write_dump
from cotcal.vtests import repose, repose_measure

OPTIONS = {"n_particles": None, "outlet_z": 0.2, "plate_half": [1.0, 1.0], "n_views": 4,
           "flank": [0.2, 0.8], "audit": True, "settle_speed": 0.005, "hold_chunks": 10,
           "max_overlap_ratio": 0.3, "soft_overlap_ratio": 0.2}


def write_run(run_dir, x, y, z, r, *, inserted=None, atoms=None, streak=10, vmax=0.001,
              peak=2.4):
    n = len(x)
    inserted = n if inserted is None else inserted
    atoms = n if atoms is None else atoms
    run_dir.mkdir(parents=True, exist_ok=True)
    log = [
        "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)",
        "    Step    Atoms         KinEng           vmax ",
        f"       1       {inserted}  4.0e-08   {peak}",
        f"      83       {inserted}  1.0e-08   {vmax}",
        "Loop time of 0.01 on 1 procs for 83 steps with 12 atoms",
        f"COTCAL_INSERTED {inserted}",
        f"COTCAL_STATUS atoms {atoms} time 2.5 vmax {vmax} streak {streak}",
        "COTCAL_RUN_COMPLETE",
    ]
    (run_dir / "log.liggghts").write_text("\n".join(log) + "\n")
    ids = np.arange(1, n + 1)
    snap = snapshot_from_arrays(1000, {
        "id": ids, "type": np.ones(n, int), "x": x, "y": y, "z": z,
        "vx": np.zeros(n), "vy": np.zeros(n), "vz": np.zeros(n), "radius": r,
        "mass": 4 / 3 * math.pi * np.asarray(r) ** 3 * 85.43})
    write_dump(run_dir / "final.dump", snap)
    return {**OPTIONS, "n_particles": inserted}


def cone(angle=40.0, radius=0.003, height=0.06):
    """A solid cone of touching spheres (cubic lattice, 1 % overlap) of slope ``angle``."""
    step = 1.98 * radius
    tan_a = math.tan(math.radians(angle))
    base = height / tan_a
    grid = np.arange(-base, base + step, step)
    gx, gy, gz = np.meshgrid(grid, grid, np.arange(radius, height + radius, step), indexing="ij")
    keep = gz - radius <= tan_a * (base - np.hypot(gx, gy)) + 1e-12
    return gx[keep], gy[keep], gz[keep], np.full(int(keep.sum()), radius)


RELAXED = {"max_overlap_ratio": 1.0, "soft_overlap_ratio": 1.0}


def test_shell_heap_of_the_extractor_tests_is_one_cluster_at_its_own_overlaps():
    x, y, z, r = synthetic_heap(40.0, height=0.05, radius=0.0025)
    assert repose_measure.heap_cluster(x, y, z, r, tolerance=0.5).sum() > 0.95 * len(x)


def test_cone_angle_funnel_and_strays_are_counted(tmp_path):
    x, y, z, r = cone(40.0)
    x = np.r_[x, 0.0, 0.02, 0.8]           # two spheres still in the funnel, one stray
    y = np.r_[y, 0.0, 0.0, 0.0]
    z = np.r_[z, 0.25, 0.23, 0.003]
    r = np.r_[r, 0.003, 0.003, 0.003]
    # 8 views, as the cases use: this cubic lattice is aligned with the 0° and 90° views, where its
    # outline is kinked by ~3° and the tangent to the outer tops reads the kink (40.78° on 4 views)
    options = {**write_run(tmp_path, x, y, z, r), "n_views": 8}
    responses, warnings = repose.measure(tmp_path, options)
    assert responses["repose_angle_deg"] == pytest.approx(40.0, abs=0.5)
    assert responses["heap_formed"] == 1
    assert responses["retained_in_funnel"] == 2
    assert responses["n_scattered"] == 1
    # mass balance: every inserted particle is on the plate or in the funnel
    assert responses["n_on_plate"] + responses["retained_in_funnel"] == responses["n_inserted"]
    assert responses["n_heap"] + responses["n_scattered"] == responses["n_on_plate"]
    assert responses["heap_height_mm"] == pytest.approx(65, abs=3)  # apex = sphere tops
    assert responses["max_overlap_ratio"] == pytest.approx(0.01, abs=1e-6)
    assert any("stayed in the funnel" in w for w in warnings)
    assert (tmp_path / "audit.png").stat().st_size > 10_000
    assert responses["settled"] == 1 and responses["peak_speed"] == pytest.approx(2.4)


def test_single_layer_is_no_pile_recorded_as_zero(tmp_path):
    # a row of touching spheres on the plate: its silhouette is a row of outlines, not a flank
    r = np.array([0.013, 0.015, 0.025, 0.02, 0.015])
    x = np.cumsum(np.r_[0, r[:-1] + r[1:]])
    options = write_run(tmp_path, x, np.zeros(5), r.copy(), r)
    responses, warnings = repose.measure(tmp_path, options)
    assert responses["repose_angle_deg"] == 0.0
    assert responses["heap_formed"] == 0
    assert math.isfinite(responses["silhouette_angle_deg"]) and responses[
        "silhouette_angle_deg"] > 0
    assert any("no pile formed" in w for w in warnings)


def test_lost_particles_fail(tmp_path):
    x, y, z, r = cone(35.0)
    options = write_run(tmp_path, x[:-1], y[:-1], z[:-1], r[:-1], inserted=len(x),
                        atoms=len(x) - 1)
    with pytest.raises(MeasurementError, match="lost"):
        repose.measure(tmp_path, options)


def test_short_insertion_fails(tmp_path):
    x, y, z, r = cone(35.0)
    options = write_run(tmp_path, x, y, z, r)
    options["n_particles"] = len(x) + 3
    with pytest.raises(MeasurementError, match="inserted"):
        repose.measure(tmp_path, options)


def test_sinking_spheres_fail(tmp_path):
    r = np.array([0.015, 0.015, 0.015])
    # the top sphere sits 40 % of the radius sum deep in the lower pair: δ/(r_i+r_j) = 0.4
    x = np.array([-0.015, 0.015, 0.0])
    z = np.array([0.015, 0.015, 0.015 + math.sqrt(0.018**2 - 0.015**2)])
    options = write_run(tmp_path, x, np.zeros(3), z, r)
    with pytest.raises(MeasurementError, match="sank"):
        repose.measure(tmp_path, options)


def test_blow_up_speed_fails(tmp_path):
    x, y, z, r = cone(35.0)
    options = write_run(tmp_path, x, y, z, r, peak=35.0)
    with pytest.raises(MeasurementError, match="blew apart"):
        repose.measure(tmp_path, {**options, **RELAXED})


def test_unsettled_heap_is_kept_with_a_warning(tmp_path):
    x, y, z, r = cone(38.0)
    options = write_run(tmp_path, x, y, z, r, streak=2, vmax=0.9)
    responses, warnings = repose.measure(tmp_path, {**options, **RELAXED, "audit": False})
    assert responses["settled"] == 0
    assert any("not settled" in w for w in warnings)
    assert not (tmp_path / "audit.png").exists()


def test_everything_in_the_funnel_is_no_heap(tmp_path):
    r = np.full(3, 0.02)
    options = write_run(tmp_path, np.array([0.0, 0.04, -0.04]), np.zeros(3),
                        np.array([0.22, 0.24, 0.24]), r)
    with pytest.raises(MeasurementError, match="stayed in the funnel"):
        repose.measure(tmp_path, options)


def test_heap_cluster_takes_the_largest_touching_group():
    r = np.array([0.01, 0.01, 0.01, 0.01, 0.01])
    x = np.array([0.0, 0.02, 0.04, 0.5, 0.52])
    mask = repose_measure.heap_cluster(x, np.zeros(5), np.full(5, 0.01), r)
    assert mask.tolist() == [True, True, True, False, False]


def test_max_pair_overlap_definitions():
    r = np.array([0.01, 0.03])
    x = np.array([0.0, 0.036])  # overlap 4 mm
    relative, of_smaller = repose_measure.max_pair_overlap(x, np.zeros(2), np.zeros(2), r)
    assert relative == pytest.approx(0.1) and of_smaller == pytest.approx(0.4)
