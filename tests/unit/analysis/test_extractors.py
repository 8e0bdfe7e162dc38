"""The extractor library on a real LIGGGHTS run and on arrays with known answers.

The run (tests/data/custom/run/) is one replicate of tests/data/custom/discharge.toml: 300 spheres
of 4 and 5 mm drained through a funnel (outlet 25 mm at z = 40 mm) onto a box floor; how it was
made is in the header of that case file. Each extractor is compared with the same quantity
computed another way (Monte Carlo volume, mass conservation, the repose measurement itself).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cotcal.analysis import extractors as ex
from cotcal.analysis.clusters import heap_cluster
from cotcal.analysis.heap import repose_angle
from cotcal.analysis.regions import fraction_inside, parse_plane, parse_region
from cotcal.errors import MeasurementError, ParseError
from cotcal.parsers.dump import iter_dump, read_last_frame
from cotcal.parsers.dump_write import snapshot_from_arrays
from cotcal.parsers.log import deck_timestep, read_log
from tests.conftest import DATA

RUN = DATA / "custom" / "run"
FLOOR = {"shape": "box", "lo": [-0.1, -0.1, 0.0], "hi": [0.1, 0.1, 0.035]}
CORE = {"shape": "cylinder", "center": [0.0, 0.0], "radius": 0.008, "span": [0.0, 0.006]}
BELOW_OUTLET = {"point": [0.0, 0.0, 0.04], "normal": [0.0, 0.0, -1.0]}
ABOVE_OUTLET = {"shape": "box", "lo": [-0.1, -0.1, 0.04], "hi": [0.1, 0.1, 0.12]}


@pytest.fixture(scope="module")
def final():
    return read_last_frame(RUN / "final.dump")[0]


@pytest.fixture(scope="module")
def log():
    return read_log(RUN / "log.liggghts")


@pytest.fixture(scope="module")
def flow(log):
    frames = list(iter_dump(RUN / "flow.dump.gz"))
    return frames, np.array([f.timestep for f in frames], float) * deck_timestep(log.text)


# ----------------------------------------------------------------------------- regions
def test_a_sphere_cut_through_its_centre_is_half_inside():
    box = parse_region({"shape": "box", "lo": [0, -1, -1], "hi": [1, 1, 1]})
    assert fraction_inside(box, [[0.0, 0.0, 0.0]], [0.1])[0] == pytest.approx(0.5, abs=1e-3)


@pytest.mark.parametrize("depth", [0.1, 0.5, 1.5])
def test_a_cap_has_the_volume_of_the_formula(depth):
    r = 0.002
    h = depth * r  # cap height inside a half-space z <= -r + h
    box = parse_region({"shape": "box", "lo": [-1, -1, -1], "hi": [1, 1, -r + h]})
    cap = h * h * (3 * r - h) / (4 * r**3)
    assert fraction_inside(box, [[0.0, 0.0, 0.0]], [r])[0] == pytest.approx(cap, abs=0.004)


def test_a_cylinder_region_counts_spheres_clear_of_its_wall_whole():
    cyl = parse_region({"shape": "cylinder", "center": [0, 0], "radius": 0.01, "span": [0, 0.01]})
    share = fraction_inside(cyl, [[0, 0, 0.005], [0.05, 0, 0.005], [0.01, 0, 0.005]], [0.002] * 3)
    assert share[0] == 1.0 and share[1] == 0.0 and 0.4 < share[2] < 0.6
    assert cyl.volume == pytest.approx(math.pi * 1e-4 * 0.01)


@pytest.mark.parametrize("raw, message", [
    ({"shape": "sphere"}, "box\" or \"cylinder"),
    ({"shape": "box", "lo": [0, 0, 1], "hi": [1, 1, 0]}, "lo < hi"),
    ({"shape": "box", "lo": [0, 0], "hi": [1, 1, 1]}, "list of 3 numbers"),
    ({"shape": "cylinder", "center": [0, 0], "radius": -1, "span": [0, 1]}, "radius"),
    ({"shape": "cylinder", "center": [0, 0], "radius": 1, "span": [0, 1], "hight": 2}, "hight"),
    ([0, 1], "a region is a table"),
])
def test_bad_regions_say_what_is_wrong(raw, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        parse_region(raw)


def test_a_plane_normal_is_normalised_and_points_past():
    plane = parse_plane({"point": [0, 0, 1], "normal": [0, 0, -2]})
    assert plane.normal == (0.0, 0.0, -1.0)
    assert plane.past(np.array([[0, 0, 0.5], [0, 0, 1.5]])).tolist() == [True, False]


# ----------------------------------------------------------------------------- last frame
def test_bulk_density_and_packing_agree_with_a_monte_carlo_volume(final):
    density = ex.bulk_density(final, [], region=CORE, types=None, partial="volume")
    packing = ex.packing_fraction(final, [], region=CORE, types=None, partial="volume")
    # independently: random points in the cylinder, covered by some sphere?
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(1)
    n = 50_000  # sd of the estimate ~0.002
    rho, phi = 0.008 * np.sqrt(rng.random(n)), 2 * np.pi * rng.random(n)
    pts = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), 0.006 * rng.random(n)])
    c = np.column_stack([final["x"], final["y"], final["z"]])
    r = np.asarray(final["radius"])
    dist, idx = cKDTree(c).query(pts, k=8)  # a point may lie in a big sphere, nearer a small one
    covered = np.mean(np.any(dist <= r[np.minimum(idx, len(r) - 1)], axis=1))
    assert packing == pytest.approx(covered, abs=0.01)
    assert 0.3 < packing < 0.7
    # one density in the whole sample: bulk density = packing × particle density
    assert density == pytest.approx(packing * 1250.0, rel=1e-6)  # dump masses: 6 digits


def test_centre_counting_differs_from_volume_counting_in_a_small_region(final):
    by_centre = ex.packing_fraction(final, [], region=CORE, types=None, partial="centre")
    by_volume = ex.packing_fraction(final, [], region=CORE, types=None, partial="volume")
    assert by_centre != by_volume  # a 16 mm region cuts many 4-5 mm spheres


def test_mass_and_count_on_the_floor_are_the_whole_sample(final, log):
    total = float(np.sum(final["mass"]))
    assert ex.mass_in_region(final, [], region=FLOOR, types=None) == pytest.approx(total)
    assert ex.mass_in_region(final, [], region=None, types=None) == pytest.approx(total)
    assert ex.count_in_region(final, [], region=FLOOR, types=None) == 300
    assert ex.count_in_region(final, [], region=ABOVE_OUTLET, types=None) == 0
    assert ex.count_in_region(final, [], region=None, types=[2]) == 0  # type 2 is the steel


def test_mass_comes_from_radius_and_density_without_a_mass_column():
    frame = snapshot_from_arrays(0, {"id": np.arange(1, 3), "x": np.zeros(2), "y": np.zeros(2),
                                     "z": np.array([0.0, 1.0]), "radius": np.full(2, 0.01),
                                     "density": np.full(2, 1000.0)})
    expected = 4 / 3 * math.pi * 1e-6 * 1000
    assert ex.mass_in_region(frame, [], region=None, types=None) == pytest.approx(2 * expected)
    bare = snapshot_from_arrays(0, {"id": np.arange(1, 3), "x": np.zeros(2), "y": np.zeros(2),
                                    "z": np.zeros(2)})
    with pytest.raises(ParseError, match="lacks column.*mass"):
        ex.mass_in_region(bare, [], region=None, types=None)


def test_heap_angle_is_the_repose_measurement_of_the_largest_cluster(final):
    warnings: list[str] = []
    angle = ex.heap_angle(final, warnings, base_z=0.0, n_views=4, flank=[0.2, 0.8],
                          region=FLOOR, types=None, largest_cluster=True, no_pile="fail")
    x, y, z, r = (np.asarray(final[k], float) for k in ("x", "y", "z", "radius"))
    keep = heap_cluster(x, y, z, r)
    direct = repose_angle(x[keep], y[keep], z[keep], r[keep], base_z=0.0, n_views=4)
    assert angle == pytest.approx(direct.angle_deg)
    assert 15 < angle < 40  # 300 frictional spheres on a rough floor
    height = ex.heap_height(final, [], base_z=0.0, n_views=4, flank=[0.2, 0.8], region=FLOOR,
                            types=None, largest_cluster=True, no_pile="fail")
    assert height == pytest.approx(direct.apex_height)
    assert any("strays" in w for w in warnings) == bool((~keep).any())


def test_a_single_layer_has_no_heap_angle():
    n = 10
    layer = snapshot_from_arrays(0, {"id": np.arange(1, n + 1), "x": np.arange(n) * 0.0099,
                                     "y": np.zeros(n), "z": np.full(n, 0.005),
                                     "radius": np.full(n, 0.005)})
    settings = {"base_z": 0.0, "n_views": 4, "flank": [0.2, 0.8], "region": None, "types": None,
                "largest_cluster": True}
    with pytest.raises(MeasurementError, match="no pile"):
        ex.heap_angle(layer, [], no_pile="fail", **settings)
    warnings: list[str] = []
    assert ex.heap_angle(layer, warnings, no_pile="zero", **settings) == 0.0
    assert "recorded as 0°" in warnings[0]


# ----------------------------------------------------------------------------- every frame
def test_flow_through_the_outlet_equals_flow_out_of_the_funnel(flow):
    frames, times = flow
    through = ex.mass_flow_rate(frames, times, [], plane=BELOW_OUTLET, region=None,
                                window=[0.15, 0.35], types=None)
    out_of = ex.mass_flow_rate(frames, times, [], plane=None, region=ABOVE_OUTLET,
                               window=[0.15, 0.35], types=None)
    assert through == pytest.approx(out_of, rel=1e-9)  # mass is conserved
    # the sample (16.6 g) drains in ~0.35 s: a mean rate of the right size
    assert 0.03 < through < 0.08


def test_a_known_flow_rate_is_recovered():
    # particle i falls at 1 m/s and crosses z = 0 at t = 0.1 i + 0.05: one 0.05 kg particle every
    # 0.1 s, i.e. 0.5 kg/s downwards
    frames, times = [], np.arange(6) * 0.1
    for t in times:
        z = (np.arange(10) * 0.1 - t) + 0.05
        frames.append(snapshot_from_arrays(0, {"id": np.arange(1, 11), "x": np.zeros(10),
                                               "y": np.zeros(10), "z": z,
                                               "mass": np.full(10, 0.05)}))
    down = {"point": [0, 0, 0], "normal": [0, 0, -1]}
    up = {"point": [0, 0, 0], "normal": [0, 0, 1]}
    assert ex.mass_flow_rate(frames, times, [], plane=down, region=None, window=[0, 0.5],
                             types=None) == pytest.approx(0.5)
    assert ex.mass_flow_rate(frames, times, [], plane=up, region=None, window=[0, 0.5],
                             types=None) == pytest.approx(-0.5)


def test_a_window_with_fewer_than_two_frames_is_refused(flow):
    frames, times = flow
    with pytest.raises(MeasurementError, match="1 dump frame"):
        ex.mass_flow_rate(frames, times, [], plane=BELOW_OUTLET, region=None,
                          window=[0.2, 0.21], types=None)


# ----------------------------------------------------------------------------- log
def test_thermo_values_at_the_end(log):
    last_run = log.runs[-1]
    assert ex.thermo(log, [], column="KinEng", reduce="last") == pytest.approx(last_run["KinEng"][-1])
    # LIGGGHTS prints c_vmax as "vmax": both names work
    assert ex.thermo(log, [], column="c_vmax", reduce="max") == pytest.approx(
        max(float(np.max(r["vmax"])) for r in log.runs if "vmax" in r))
    assert ex.thermo(log, [], column="atoms", reduce="last") == 300
    with pytest.raises(MeasurementError, match="no run of the log prints column 'c_flow'.*KinEng"):
        ex.thermo(log, [], column="c_flow", reduce="last")


def test_printed_values_and_the_deck_timestep(log):
    assert ex.printed(log, [], prefix="INSERTED", field=1) == 300
    with pytest.raises(MeasurementError, match="no line starting with 'MASS_OUT'"):
        ex.printed(log, [], prefix="MASS_OUT", field=1)
    deck = (RUN / "in.liggghts").read_text()
    dt = float(next(line.split()[1] for line in deck.splitlines() if line.startswith("timestep")))
    assert deck_timestep(log.text) == dt


# ----------------------------------------------------------------------------- settings
@pytest.mark.parametrize("raw, message", [
    ({"extractor": "bulk_densty"}, "did you mean 'bulk_density'"),
    ({"extractor": "bulk_density"}, "needs setting `region`"),
    ({"extractor": "bulk_density", "region": CORE, "partal": "volume"}, "did you mean `partial`"),
    ({"extractor": "bulk_density", "region": CORE, "partial": "half"}, "setting `partial`"),
    ({"extractor": "mass_flow_rate", "dump": "f.dump", "window": [0.3, 0.1],
      "plane": BELOW_OUTLET}, "setting `window`"),
    ({"extractor": "mass_flow_rate", "dump": "f.dump", "window": [0.1, 0.3]}, "exactly one"),
    ({"extractor": "heap_angle", "n_views": 0}, "setting `n_views`"),
    ({"extractor": "count_in_region", "types": [0]}, "setting `types`"),
    ({"extractor": "python", "entry": "nocolon"}, "module:function"),
    ({"extractor": "heap_angle", "dump": "../other/final.dump"}, "a file name in the run directory"),
])
def test_bad_settings_name_the_setting(raw, message):
    with pytest.raises(ValueError, match=message):
        ex.check_response(raw)


def test_defaults_are_filled_in():
    assert ex.check_response({"extractor": "heap_angle"}) == {
        "extractor": "heap_angle", "dump": "final.dump", "types": None, "base_z": 0.0,
        "n_views": 4, "flank": [0.2, 0.8], "region": None, "largest_cluster": True,
        "no_pile": "fail"}
