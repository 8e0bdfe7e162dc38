"""Mass-balance bookkeeping, zones, summary statistics, deck and plan of the spread test."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from cotcal import meshes
from cotcal.config import load_case
from cotcal.errors import ConfigError
from cotcal.runner import RunnerSettings
from cotcal.vtests import spread, spread_campaign, spread_machine, spread_measure

ZONE_KEYS = ("feeder", "belt", "left", "spill")


@pytest.fixture(scope="module")
def case():
    from tests.conftest import ROOT

    return load_case(ROOT / "cases" / "cotton.toml")


def row(n_all=100, m_stalk=3.9, m_res=0.09, stalk=None, res=None, n_res=36):
    """A balance.txt row; ``stalk``/``res`` map zone → mass (default: everything on the belt)."""
    stalk = stalk if stalk is not None else {"belt": m_stalk}
    res = res if res is not None else {"belt": m_res}
    out = {"t": 1.0, "vib": 0, "n_all": n_all, "n_res": n_res, "m_stalk": m_stalk, "m_res": m_res}
    for z in ZONE_KEYS:
        out[f"m_stalk_{z}"] = stalk.get(z, 0.0)
        out[f"m_res_{z}"] = res.get(z, 0.0)
    return out


def balance(first, last, atoms=100):
    return spread_measure.mass_balance(first, last, expected_atoms=atoms, expected_stalk_mass=3.9,
                               expected_residue_mass=0.09)


def test_closed_balance_has_no_problem():
    start = row(stalk={"feeder": 3.9}, res={"feeder": 0.09})
    end = row(stalk={"belt": 3.0, "feeder": 0.5, "left": 0.3, "spill": 0.1},
              res={"belt": 0.08, "left": 0.01})
    figures, problems, warnings = balance(start, end)
    assert problems == []
    assert figures["atoms_lost"] == 0
    assert figures["stalk_on_belt_pct"] == pytest.approx(100 * 3.0 / 3.9)
    shares = [figures[f"stalk_{k}_pct"] for k in ("in_feeder", "on_belt", "left_belt", "spilled",
                                                 "elsewhere")]
    assert sum(shares) == pytest.approx(100.0)
    assert figures["stalk_elsewhere_pct"] == pytest.approx(0.0, abs=1e-9)
    assert figures["residue_left_belt_pct"] == pytest.approx(100 * 0.01 / 0.09)
    # leaving on the belt is counted and reported, not a failure
    assert any("left on the belt" in w for w in warnings)
    assert any("spilled" in w for w in warnings)


def test_lost_particles_fail_the_run():
    _, problems, _ = balance(row(n_all=100), row(n_all=85))
    assert any(p.startswith("particles lost: 100 → 85") for p in problems)


def test_incomplete_insertion_fails_the_run():
    _, problems, _ = balance(row(n_all=90), row(n_all=90))
    assert problems == ["insertion incomplete: 90 of 100 atoms inserted"]


def test_inserted_mass_must_match_the_mixture():
    _, problems, _ = balance(row(m_stalk=3.5), row(m_stalk=3.5))
    assert len(problems) == 1 and "stalk mass" in problems[0]


def test_airborne_mass_is_elsewhere():
    figures, problems, _ = balance(row(), row(stalk={"belt": 3.0}))
    assert not problems
    assert figures["stalk_elsewhere_pct"] == pytest.approx(100 * 0.9 / 3.9)


def test_sphere_masses_split_clump_mass():
    mass = np.array([0.03, 0.03, 0.03, 0.002, 0.05, 0.05])
    body = np.array([7, 7, 7, -1, 2, 2])
    assert spread_measure.sphere_masses(mass, body).tolist() == pytest.approx(
        [0.01, 0.01, 0.01, 0.002, 0.025, 0.025])


def test_zones_classify_hand_placed_centres(case):
    test = case.tests.spread
    cond = test.conditions[0]  # baffle 15°
    m = spread_machine.machine(test, cond)
    zones = m.zones()
    tip_x = 0.25 * math.cos(math.radians(15))
    pts = {
        "feeder": [(-0.4, 0.0, 0.16), (-0.1, 0.3, 0.6), (0.1, 0.0, 0.15 - 0.1 * math.tan(
            math.radians(15)) + 0.006)],  # in the box, above it, on the baffle
        "belt": [(0.5, 0.0, 0.01), (0.1, 0.0, 0.02), (tip_x + 0.01, -0.4, 0.05)],  # under baffle
        "left": [(m.belt_x1 + 0.1, 0.0, -0.19)],
        "spill": [(0.3, 0.58, -0.19), (-0.4, 0.0, -0.19)],
        "other": [(0.5, 0.58, 0.05)],  # outside the skirts, above the catch floor
    }
    for name, centres in pts.items():
        x, y, z = np.array(centres).T
        got = [spread_machine.ZONES[i] for i in spread_machine.classify(x, y, z, zones)]
        assert got == [name] * len(centres), (name, got)


def test_summary_reproduces_the_papers_mean_relative_error(case):
    """Fed the paper's own EDEM values, the statistics give its 4.91 % (Table 12)."""
    test = case.tests.spread
    results = []
    for cond in test.conditions:
        for k in range(3):
            results.append({"labels": {"condition": cond.name}, "status": "ok", "responses": {
                "exposed_fraction_pct": cond.paper_simulated_pct + (k - 1) * 0.5,
                "exposed_on_belt_pct": 99.0, "residues_feeder": 0, "box_emptied": 1,
                "vibration_time_s": 7.0}})
    results.append({"labels": {"condition": "test4"}, "status": "failed", "responses": {}})
    out = spread_campaign.summarise(test, results)
    assert out["mean_relative_error_pct"] == pytest.approx(4.91, abs=0.005)
    t1 = out["conditions"]["test1"]
    assert t1["mean_pct"] == pytest.approx(97.36)
    assert t1["sd_pct"] == pytest.approx(0.5)
    assert t1["rel_error_pct"] == pytest.approx(4.83, abs=0.01)  # Table 12 column
    assert out["conditions"]["test4"]["n_failed"] == 1
    assert out["conditions"]["test4"]["paper_rel_error_pct"] == pytest.approx(6.69, abs=0.01)


def test_summary_without_results_is_nan(case):
    out = spread_campaign.summarise(case.tests.spread, [])
    assert math.isnan(out["mean_relative_error_pct"])
    assert out["n_conditions_with_results"] == 0


def test_deck_has_one_mesh_wall_belt_speed_and_the_stroke(case):
    test = case.tests.spread
    spec = spread.make_point(case, test.conditions[1], 0)  # 30 Hz, 15°
    deck = spec.files["in.liggghts"]
    assert len(re.findall(r"^fix .* wall/gran ", deck, re.M)) == 1
    assert "mesh n_meshes 4 meshes box baffle belt frame" in deck
    assert "surface_vel 0.06 0.0 0.0" in deck
    # 2 mm along 30° above horizontal, period 1/30 s, on box and baffle
    assert deck.count("wiggle amplitude 0.001732050808 0.0 0.001 period 0.03333333333") == 2
    assert "move/mesh mesh belt" not in deck
    # one insertion per template, exact counts, serial (no `processors`)
    mix = spread.mixture(case, test)
    inserts = re.findall(r"insert/rate/region .* nparticles (\d+) ", deck)
    assert sorted(map(int, inserts)) == sorted(t.count for t in mix.templates if t.count)
    assert "processors" not in deck
    seeds = [int(s) for s in re.findall(r"(?:particletemplate/\S+|discrete|seed) (\d{5,})", deck)
             if int(s) > 10_000_000]  # not the run seed in the header comment
    assert len(seeds) == 3 * len(inserts) == len(set(seeds))
    # the runner's Atoms-column loss check must not see an `atoms` column
    thermo = re.search(r"^thermo_style .*$", deck, re.M).group(0)
    assert "atoms" not in thermo.split()
    assert deck.rstrip().endswith('print "COTCAL_RUN_COMPLETE"')
    assert {"box.stl", "baffle.stl", "belt.stl", "frame.stl", "stalk15.ms", "stalk55.ms"} <= set(
        spec.files)
    assert "soft_particles  yes" in deck and "hard_particles  yes" in deck


def test_stiffness_scaling_is_visible_in_deck_labels_and_dt(case):
    test = case.tests.spread
    spec = spread.make_point(case, test.conditions[0], 0)
    scale = test.stalk_youngs_modulus_scale
    assert spec.labels["stalk_E_scale"] == scale
    assert f"= {scale:.10g} x 1860000000" in spec.files["in.liggghts"]
    full = load_case(case_path(case), ["tests.spread.stalk_youngs_modulus_scale=1.0"])
    dt_full, _ = spread.timestep(full, full.tests.spread)
    dt_soft, _ = spread.timestep(case, test)
    assert dt_soft / dt_full == pytest.approx(scale ** -0.5, rel=1e-6)
    assert dt_full == pytest.approx(0.2 * 2.047e-5 * 0.9, rel=0.01)  # notes: T_R 2.047e-5 at 5 mm


def case_path(case):
    from cotcal.config import case_path as path

    return path(case)


def test_plan_rows_show_atoms_steps_and_time(case):
    rows = spread.plan(case)
    keys = {"setup", "atoms", "runs", "rayleigh_time_s", "timestep_s", "steps_per_run",
            "shear_modulus_pa", "resting_overlap_mm", "impact_overlap_mm", "est_wall_s_per_run",
            "disk_mb_per_run"}
    # the protocol's identification, the four conditions, then the full mode's checks: two
    # sensitivity variants, the stroke angle's second value, the stiff stalk
    assert [r["setup"] for r in rows] == ["identify on test1", "test1", "test2", "test3", "test4",
                                          "wrong_low", "wrong_high", "stroke_20deg", "E×0.053763"]
    ident = case.tests.spread.identification
    assert rows[0]["runs"] == len(ident.levels) * ident.replicates == 20
    for r in rows:
        assert keys <= set(r)
        assert r["atoms"] == spread.mixture(case, case.tests.spread).atoms
        assert r["steps_per_run"] > 100_000 and r["est_wall_s_per_run"] > 60
        assert r["est_wall_s_per_run"] <= r["est_wall_s_per_run_max"]
    stiff, soft = rows[-1], rows[1]
    assert stiff["runs"] == 6 and stiff["timestep_s"] < soft["timestep_s"] / 3
    assert stiff["est_wall_s_per_run"] > 2.5 * soft["est_wall_s_per_run"]


def test_mpi_is_refused(case, tmp_path):
    settings = RunnerSettings("liggghts", mpi_ranks=2)
    with pytest.raises(ConfigError, match="serial"):
        spread_campaign.run_campaign(case, tmp_path, settings, progress=False)


def test_machine_meshes(case):
    test = case.tests.spread
    m = spread_machine.machine(test, test.conditions[2])  # 13°
    parts = spread_machine.machine_meshes(test, m)
    assert {k: len(v.cells_dict["triangle"]) for k, v in parts.items()} == {
        "box": 8 + 4, "baffle": 6, "belt": 2, "frame": 14}  # open box + material baffle + wall
    # the outlet chute keeps its own 15° whatever the condition's baffle angle (13° here)
    plate = parts["baffle"].points
    assert plate[:, 0].max() == pytest.approx(0.25 * math.cos(math.radians(15)))
    assert plate[:, 2].min() == pytest.approx(0.15 - 0.25 * math.sin(math.radians(15)))
    lo, hi = m.domain[0::2], m.domain[1::2]
    for mesh in parts.values():  # LIGGGHTS: meshes must lie inside the domain
        assert np.all(mesh.points >= np.array(lo) + 0.005)
        assert np.all(mesh.points <= np.array(hi) - 0.005)
    # the material baffle: its lower edge gate_length·cos 13° before the lip, the opening under it
    # hinge − gate_length·sin 13°, the condition's angle
    edge = parts["box"].points[16:]
    a = math.radians(13)
    assert edge[:, 0].min() == pytest.approx(-test.gate_length * math.cos(a))
    assert edge[:, 2].min() - m.floor_z == pytest.approx(
        test.gate_hinge_height - test.gate_length * math.sin(a))
    # the factory sits over the hopper, behind the baffle
    assert m.box_x0 < m.factory[0] and m.factory[1] < -test.gate_length * math.cos(a)
    box = meshes.open_box(0.75, 1.0, 0.45, floor_z=0.15)
    assert box.points[:, 2].max() == pytest.approx(0.60)
    assert box.points[:, 0].min() == pytest.approx(-0.75)


GATE = ["tests.spread.box_size=[1.10,1.0,0.45]", "tests.spread.gate_length=0.35",
        "tests.spread.gate_hinge_height=0.15", "tests.spread.gate_gap=0",
        "tests.spread.trough_length=0"]


def test_metering_gate_is_checked(case):
    path = case_path(case)
    vertical = ["tests.spread.gate_length=0", "tests.spread.trough_length=0.65"]
    with pytest.raises(ConfigError, match="largest residue"):
        load_case(path, [*vertical, "tests.spread.gate_gap=0.05"])
    with pytest.raises(ConfigError, match="do not fit"):
        load_case(path, [*vertical, "tests.spread.gate_gap=0.11",
                         "tests.spread.trough_length=0.80"])
    with pytest.raises(ConfigError, match="choose one gate"):
        load_case(path, ["tests.spread.gate_gap=0.11"])
    with pytest.raises(ConfigError, match="largest residue"):  # the material baffle's opening
        load_case(path, ["tests.spread.gate_hinge_height=0.20"])


def test_gate_gap_follows_the_baffle_angle_and_factory_sits_behind_it(case):
    gated = load_case(case_path(case), GATE)
    test = gated.tests.spread
    for cond in test.conditions:
        m = spread_machine.machine(test, cond)
        box = spread_machine.machine_meshes(test, m)["box"]
        assert len(box.cells_dict["triangle"]) == 8 + 4  # open box + gate plate + front wall
        a = math.radians(cond.baffle_angle_deg)
        edge_x = -0.35 * math.cos(a)
        # the lowest gate point is the plate's lower edge: gap above the floor
        gate_pts = box.points[box.points[:, 0] > -1.0]
        inner = gate_pts[(gate_pts[:, 0] > -0.99) & (gate_pts[:, 2] > m.floor_z + 1e-9)]
        assert inner[:, 2].min() - m.floor_z == pytest.approx(0.15 - 0.35 * math.sin(a))
        assert m.factory[1] < edge_x  # nothing falls onto the gate
        assert m.factory[0] > m.box_x0
    gap15 = 0.15 - 0.35 * math.sin(math.radians(15))
    gap13 = 0.15 - 0.35 * math.sin(math.radians(13))
    assert gap15 < gap13  # steeper baffle, narrower outlet


def test_gate_must_pass_the_largest_residue(case):
    with pytest.raises(ConfigError, match="largest residue"):
        load_case(case_path(case), [*GATE, "tests.spread.gate_hinge_height=0.10"])


def test_spreading_figures_of_a_synthetic_deposit_and_feeder_series():
    """Half a layer of 10 mm stalk spheres over 1 m of a 1 m belt; a feeder emptying linearly."""
    from cotcal.analysis.spreading import layer_density

    d, rho = 0.010, 1020.0
    xs = (np.arange(100) + 0.5) * d + 0.3
    ys = (np.arange(0, 100, 2) + 0.5) * d - 0.5  # every other stalk: half a layer
    x, y = (a.ravel() for a in np.meshgrid(xs, ys))
    n = x.size
    frame = {"x": x, "y": y, "z": np.full(n, d / 2), "type": np.ones(n, int),
             "radius": np.full(n, d / 2)}
    mass = np.full(n, rho * math.pi * d ** 3 / 6)
    t = np.arange(0.0, 31.0, 0.1)
    fill = 1.0
    feeder = np.clip(2.0 - 0.1 * (t - fill), 0.0, 2.0)  # 2 kg at 0.1 kg/s after the fill
    cols = {"t": t, "m_stalk_feeder": feeder, "m_stalk": np.full(t.size, 2.0)}
    options = {"belt_width": 1.0, "layer_density": layer_density(d, rho), "pixel": 0.0025,
               "fill_time": fill}
    warnings: list[str] = []
    out = spread_measure.spreading_figures(frame, mass, np.ones(n, bool), cols, options, warnings)
    assert out["belt_layers"] == pytest.approx(0.5, rel=5e-3)
    assert out["belt_layers_weighted"] == pytest.approx(0.5, rel=5e-3)
    assert out["belt_kg_m2"] == pytest.approx(0.5 * 5.3407, rel=5e-3)
    assert out["belt_mean_layers"] == 1.0 and out["belt_multi_layer_fraction"] == 0.0
    assert out["deposit_length_m"] == pytest.approx(0.95, abs=0.01)
    assert out["discharge_t05_s"] == pytest.approx(1.0, abs=1e-6)
    assert out["discharge_t95_s"] == pytest.approx(19.0, abs=1e-6)
    assert out["discharge_time_s"] == pytest.approx(18.0, abs=1e-6)
    assert out["discharge_rate_kg_s"] == pytest.approx(0.1)
    assert warnings == []
