"""Angle-of-repose test with SJKR cohesion (paper section 2.5, Figs. 12–15).

A sample of residue spheres (the case's size classes and mass fractions, ``sample_mass`` in all)
is poured through a conical funnel (wall ``cone_half_angle_deg`` from the vertical) whose outlet
is ``outlet_height`` above a steel plate, and the run continues until the heap has settled: the
fastest particle is slower than ``settle_speed`` for ``settle_hold`` seconds, checked every
``check_interval``, with ``max_time`` at most (a LIGGGHTS ``jump`` loop; ``quit`` would exit 1).

Contact: Hertz + tangential history + ``cohesion sjkr`` + rolling friction between residues; the
walls (plate and funnel) use Hertz + tangential history + the same rolling model and *no*
cohesion, so residue–steel has none, as in the paper. Replicates differ only in their seeds: every
``particletemplate``, ``particledistribution`` and ``insert`` fix gets a distinct prime > 10000,
all chosen by the replicate number.

Responses (from the final frame, ``final.dump``): ``repose_angle_deg`` (mean over both flanks of
``n_views`` side silhouettes of the heap, :func:`cotcal.analysis.heap.repose_angle`; the heap is
the largest connected group of touching spheres on the plate, strays are ``n_scattered``; a heap
with no sphere resting on another is "no pile" and recorded as 0°, as the paper's Tables 6 and 8
do, with the outlines' ``silhouette_angle_deg`` kept for reference), ``left_deg``,
``right_deg``, ``view_sd_deg`` (spread of the 2·n_views flank angles), ``retained_in_funnel``
(particles whose centre is less than one radius below the outlet plane, i.e. still in the funnel),
``n_on_plate``, ``heap_height_mm``. A run fails with a reason when particles were lost (LIGGGHTS
deletes them silently), fewer were inserted than asked, or spheres sank into each other or into the
plate (deepest contact δ/(r_i + r_j) above ``max_overlap_ratio``, the per-sphere δ/R of the
notes). ``audit.png`` shows every view (like Fig. 15).
"""

from __future__ import annotations

import itertools
import math
import random
from dataclasses import dataclass
from typing import Any

from cotcal import __version__, cohesion, meshes, physics
from cotcal.config import Case, ReposeTest
from cotcal.errors import ConfigError
from cotcal.render import render_deck
from cotcal.seeds import seed_block
from cotcal.vtests.repose_measure import measure  # noqa: F401 - the registry contract: repose.measure()
from cotcal.workspace import PointSpec

NAME = "repose"
TEMPLATE = "repose.liggghts.j2"
FACTORS = ("restitution", "rolling_friction", "static_friction", "cohesion_energy_density")
FACTOR_LABELS = {
    "restitution": "X1 coefficient of restitution",
    "rolling_friction": "X2 rolling friction coefficient",
    "static_friction": "X3 static friction coefficient",
    "cohesion_energy_density": "X4 SJKR cohesion energy density k [J/m³]",
}
RESPONSES = ("repose_angle_deg", "left_deg", "right_deg", "retained_in_funnel", "heap_height_mm",
             "n_on_plate")
#: The screening deliberately runs cohesion values past the usable range (their sinking runs
#: locate the ceiling), so failed runs alone do not make ``cotcal run repose`` exit 1: the
#: campaign's status does.
FAILED_RUNS_ARE_ERRORS = False


@dataclass(frozen=True)
class SizeCount:
    """One size class as inserted: diameter (m), number of spheres and the mass of one (kg)."""

    diameter: float
    count: int
    mass_each: float

    @property
    def radius(self) -> float:
        return self.diameter / 2.0


# ----------------------------------------------------------------------------- configuration
def test_config(case: Case) -> ReposeTest:
    return case.section("repose")


def size_counts(case: Case, test: ReposeTest | None = None) -> list[SizeCount]:
    """Spheres per size class: ``round(fraction · sample_mass / sphere mass)``.

    Rounding keeps the sample within half a sphere of each class's share; the inserted mass is
    reported (30 g of the cotton case → 3 × 50, 2 × 40, 4 × 30, 3 × 26 mm = 29.7 g).
    """
    test = test or test_config(case)
    density = case.materials[test.material].density
    counts = []
    for size in test.sizes:
        mass = physics.sphere_mass(size.diameter / 2, density)
        counts.append(SizeCount(size.diameter, int(round(size.mass_fraction * test.sample_mass
                                                         / mass)), mass))
    if sum(c.count for c in counts) == 0:
        raise ConfigError(
            f"{case.case.name}: tests.repose.sample_mass = {test.sample_mass} kg is less than half "
            "a sphere of every size class; raise it"
        )
    return counts


def pair_e_star(case: Case, test: ReposeTest) -> float:
    mat = case.materials[test.material]
    return cohesion.pair_e_star(mat.youngs_modulus, mat.poisson_ratio, mat.youngs_modulus,
                                mat.poisson_ratio)


def overlap_ratios(case: Case, k: float, test: ReposeTest | None = None) -> dict[float, float]:
    """Resting deformation per sphere δ/R at cohesion ``k`` for every size class (diameter → δ/R)."""
    test = test or test_config(case)
    mat = case.materials[test.material]
    e_star = pair_e_star(case, test)
    return {s.diameter: cohesion.resting_overlap_ratio(k, s.diameter / 2, mat.density, e_star)
            for s in test.sizes}


def check_cohesion(case: Case, values, test: ReposeTest | None = None,
                   what: str = "cohesion") -> list[str]:
    """Guard cohesion values against the soft-material limits (notes sections 4 and 10).

    Raises
    ------
    ConfigError
        A value whose resting δ/R exceeds ``max_overlap_ratio`` for some size class.

    Returns
    -------
    list of str
        Warnings for values above ``soft_overlap_ratio``.
    """
    test = test or test_config(case)
    mat = case.materials[test.material]
    e_star = pair_e_star(case, test)
    ceiling = min(cohesion.max_k_for_overlap(test.max_overlap_ratio, s.diameter / 2, mat.density,
                                             e_star) for s in test.sizes)
    soft = min(cohesion.max_k_for_overlap(test.soft_overlap_ratio, s.diameter / 2, mat.density,
                                          e_star) for s in test.sizes)
    warnings = []
    for k in sorted(set(float(v) for v in values)):
        ratios = overlap_ratios(case, k, test)
        diameter, worst = max(ratios.items(), key=lambda item: item[1])
        shown = "sinks in (no static balance)" if not math.isfinite(worst) else f"{worst:.3f}"
        if worst > test.max_overlap_ratio:
            raise ConfigError(
                f"{case.case.name}: {what} k = {k:g} J/m³ is past the physical range of this soft "
                f"material (E = {mat.youngs_modulus:g} Pa): a {diameter * 1e3:g} mm sphere resting "
                f"on another would deform by δ/R = {shown} (limit max_overlap_ratio = "
                f"{test.max_overlap_ratio:g}, i.e. k <= {ceiling:.0f} J/m³; soft ceiling "
                f"{test.soft_overlap_ratio:g} at k ≈ {soft:.0f} J/m³). Lower the cohesion range "
                "in [tests.repose] (notes section 10: k ≲ 700 comfortable, 1100 soft, 1500 hard)"
            )
        if worst > test.soft_overlap_ratio:
            warnings.append(
                f"{what} k = {k:g} J/m³: resting δ/R = {worst:.3f} for {diameter * 1e3:g} mm "
                f"spheres, above the soft ceiling {test.soft_overlap_ratio:g} (k ≈ {soft:.0f} "
                "J/m³); contacts this deep are outside Hertz theory"
            )
    return warnings


def gamma_equivalents(case: Case, k: float, test: ReposeTest | None = None) -> dict[str, float]:
    """EDEM-equivalent JKR surface energy (J/m²) per size class for SJKR ``k`` (equal pull-off
    force of an isolated pair of equal spheres, the case's ``edem_reading``)."""
    test = test or test_config(case)
    e_star = pair_e_star(case, test)
    return {f"{s.diameter * 1e3:g}mm": cohesion.gamma_equivalent(
        k, cohesion.Contact(s.diameter / 2, s.diameter / 2, e_star), test.edem_reading)
        for s in test.sizes}


# ----------------------------------------------------------------------------- the deck
#: Samples up to this many particles keep the first seed scheme (one insertion seed reserved per
#: particle even when the sample is poured at once), so the seeds of existing campaigns, and the
#: runs they cached, stay what they were.
LEGACY_SEED_PARTICLES = 64


def seeds_per_run(n_classes: int, n_particles: int, *, poured_at_once: bool = False) -> int:
    """Seeds a run reserves: 2 per size class + 1 per insertion fix (:func:`seeds_for`)."""
    at_once = poured_at_once and n_particles > LEGACY_SEED_PARTICLES
    return 2 * n_classes + (n_classes if at_once else n_particles)


def seeds_for(replicate: int, n_classes: int, n_particles: int, *,
              poured_at_once: bool = False) -> list[int]:
    """Distinct primes > 10000 for one replicate: 2 per size class + 1 per insertion fix.

    Replicate r takes its own window of numbers (:func:`cotcal.seeds.seed_block`), so no seed
    repeats within a deck or between replicates. A sample poured at once has one insertion fix
    per class; reserving one per particle (the first scheme, kept up to
    :data:`LEGACY_SEED_PARTICLES`) made a 1158-sphere heap's windows pass 2^31 at replicate
    28 382, below every strategy's seed offsets.
    """
    if replicate < 0:
        raise ConfigError(f"replicate must be >= 0, found {replicate}")
    count = seeds_per_run(n_classes, n_particles, poured_at_once=poured_at_once)
    try:
        return seed_block(replicate, count)
    except ValueError:
        raise ConfigError(
            f"replicate {replicate}: {count} seeds per run do not fit below "
            "2^31 at this replicate number (one insertion seed per particle of a slow pour); "
            "pour the sample at once (tests.repose.pour_interval = 0) or use fewer particles"
        ) from None


def timestep(case: Case, test: ReposeTest) -> float:
    """``timestep_fraction`` of the Rayleigh time of the smallest sphere, s."""
    smallest = min(s.diameter for s in test.sizes) / 2
    return test.timestep_fraction * physics.rayleigh_time(smallest, case.materials[test.material])


def _pair_or(case: Case, a: str, b: str):
    try:
        return case.pair(a, b)
    except ConfigError:
        return None


def deck_context(case: Case, test: ReposeTest, params: dict[str, float],
                 replicate: int) -> dict[str, Any]:
    """Template variables of one repose run (SI)."""
    missing = [f for f in FACTORS if f not in params]
    if missing:
        raise ConfigError(f"repose point lacks factor(s) {', '.join(missing)}")
    mat = case.materials[test.material]
    type_names = [test.material]
    for name in (test.plate, test.funnel_material):
        if name not in type_names:
            type_names.append(name)
    ntypes = len(type_names)
    plate_type = type_names.index(test.plate) + 1
    funnel_type = type_names.index(test.funnel_material) + 1

    def matrix(prop: str, own: float, default: float) -> list[float]:
        values = []
        for a, b in itertools.product(type_names, repeat=2):
            if a == b == test.material:
                values.append(own)
                continue
            pair = _pair_or(case, a, b)
            if pair is None and test.material in (a, b):
                raise ConfigError(
                    f"{case.case.name}: the repose test needs [pairs.\"{a}-{b}\"] ({test.material}–"
                    "wall restitution, static and rolling friction from earlier calibrations)")
            values.append(getattr(pair, prop) if pair is not None else default)
        return values

    counts = size_counts(case, test)
    classes = [c for c in counts if c.count > 0]
    n_particles = sum(c.count for c in classes)
    seeds = seeds_for(replicate, len(classes), n_particles,
                      poured_at_once=test.pour_interval == 0)
    templates = [{"seed": seeds[2 * i], "dist_seed": seeds[2 * i + 1], "radius": c.radius,
                  "density": mat.density} for i, c in enumerate(classes)]
    insert_seeds = seeds[2 * len(classes):]
    dt = timestep(case, test)
    r_max = max(c.radius for c in classes)
    r_min = min(c.radius for c in classes)
    outlet_z = test.outlet_height
    top_z = outlet_z + test.funnel_height
    rim = test.outlet_diameter / 2 + test.funnel_height * math.tan(math.radians(
        test.cone_half_angle_deg))
    region_radius = max(rim - r_max - 0.005, 1.05 * r_max)
    batch, sequence = [], []
    if test.pour_interval == 0:
        # largest first: big spheres placed before small ones pack the region most easily
        order = sorted(range(len(classes)), key=lambda i: -classes[i].radius)
        total = 0
        for n, i in enumerate(order):
            total += classes[i].count
            batch.append({"template": i + 1, "cumulative": total, "seed": insert_seeds[n]})
        volume = sum(c.count * 4 / 3 * math.pi * c.radius**3 for c in classes)
        # all_in: the region must hold every sphere at a loose random packing (~0.25)
        height = max(2.4 * r_max, volume / 0.25 / (math.pi * region_radius**2))
    else:
        order = [i for i, c in enumerate(classes) for _ in range(c.count)]
        random.Random(seeds[0]).shuffle(order)
        sequence = [{"template": i + 1, "seed": insert_seeds[n]} for n, i in enumerate(order)]
        height = 2.4 * r_max
    region_z = (top_z + 0.005, top_z + 0.005 + height)
    half_x = test.plate_size[0] / 2 + 0.01
    half_y = test.plate_size[1] / 2 + 0.01
    half = max(half_x, half_y, rim + 0.01)
    chunk_steps = max(1, math.ceil(test.check_interval / dt))
    pour_steps = max(1, math.ceil(test.pour_interval / dt)) if sequence else 0
    settle_budget = max(test.max_time - (len(sequence) * pour_steps * dt), test.settle_hold)
    material = {
        "restitution": matrix("restitution", params["restitution"], 0.5),
        "friction": matrix("static_friction", params["static_friction"], 0.5),
        "rolling": matrix("rolling_friction", params["rolling_friction"], 0.0),
        "cohesion": [float(params["cohesion_energy_density"]) if i == 0 else 0.0
                     for i in range(ntypes * ntypes)],
        "rolling_damping": [test.rolling_damping] * (ntypes * ntypes),
    }
    return {
        "version": __version__, "replicate": replicate, "material": test.material,
        "plate": test.plate, "type_names": type_names, "ntypes": ntypes,
        "plate_type": plate_type, "funnel_type": funnel_type,
        "E": [case.materials[n].youngs_modulus for n in type_names],
        "nu": [case.materials[n].poisson_ratio for n in type_names],
        **material,
        "rolling_model": test.rolling_model, "rolling_stiffness": 2.25,
        "dt": dt, "gravity": test.gravity,
        "box": (-half, half, -half, half, -0.05, region_z[1] + 0.02),
        "skin": r_min,
        "templates": templates, "batch": batch, "sequence": sequence,
        "pour_interval": test.pour_interval, "pour_steps": pour_steps,
        "region_radius": region_radius, "region_z": region_z,
        "outlet_z": outlet_z, "outlet_mm": test.outlet_diameter * 1e3,
        "cone_half_angle": test.cone_half_angle_deg,
        "n_particles": n_particles, "mass_g": sum(c.count * c.mass_each for c in classes) * 1e3,
        "settle_speed": test.settle_speed,
        "hold_chunks": max(1, math.ceil(test.settle_hold / (chunk_steps * dt))),
        "chunk_steps": chunk_steps,
        "max_chunks": max(1, math.ceil(settle_budget / (chunk_steps * dt))),
        "thermo_every": chunk_steps,
        # the funnel's discharge, counted every discharge_interval (a thermo column)
        "discharge_every": (max(1, round(test.discharge_interval / dt))
                            if test.discharge_interval else None),
        "insert_seed": insert_seeds[0],
    }


#: Height of the rim round the plate (m): strays that roll to the plate edge stop there, stay in
#: the domain and count as scattered, instead of falling off and being lost (they roll at up to
#: 2 m/s on steel and reach the edge of a 2 m plate).
RIM_HEIGHT = 0.06


def tray(size_xy: tuple[float, float], rim: float = RIM_HEIGHT):
    """The base plate at z = 0 with a vertical rim of height ``rim`` round its edge (m)."""
    lx, ly = size_xy
    parts = [meshes.rectangle((0.0, 0.0, 0.0), (lx, ly))]
    for sign in (-1.0, 1.0):
        # x walls: a (rim × ly) rectangle stood up about the y axis, moved to x = ±lx/2
        wall = meshes.rotated(meshes.rectangle((0.0, 0.0, 0.0), (rim, ly)), "y", math.pi / 2)
        wall.points[:] += [sign * lx / 2, 0.0, rim / 2]
        parts.append(wall)
        wall = meshes.rotated(meshes.rectangle((0.0, 0.0, 0.0), (lx, rim)), "x", math.pi / 2)
        wall.points[:] += [0.0, sign * ly / 2, rim / 2]
        parts.append(wall)
    return meshes.merge(*parts)


#: Version of :func:`measure` (see :class:`~cotcal.workspace.PointSpec`): 2 = the tangent
#: (anchored upper hull) flank fit of 2026-12-17.
MEASURE_VERSION = 2


def make_point(case: Case, params: dict[str, float], *, phase: str, replicate: int = 0,
               labels: dict[str, Any] | None = None, audit: bool = True) -> PointSpec:
    """A repose run at ``params`` (the four factors, natural units) for one replicate."""
    test = test_config(case)
    context = deck_context(case, test, params, replicate)
    funnel = meshes.funnel(test.outlet_diameter, test.cone_half_angle_deg, test.funnel_height,
                           outlet_z=test.outlet_height)
    plate = tray(test.plate_size)
    files = {"in.liggghts": render_deck(TEMPLATE, context), "funnel.stl": meshes.stl_text(funnel),
             "plate.stl": meshes.stl_text(plate)}
    all_labels = {"phase": phase, **{f: float(params[f]) for f in FACTORS},
                  "replicate": replicate, "seed": context["insert_seed"]}
    all_labels.update(labels or {})
    options = {"n_particles": context["n_particles"], "outlet_z": test.outlet_height,
               "plate_half": [test.plate_size[0] / 2, test.plate_size[1] / 2],
               "n_views": test.n_views, "flank": list(test.flank),
               "settle_speed": test.settle_speed, "hold_chunks": context["hold_chunks"],
               "max_overlap_ratio": test.max_overlap_ratio,
               "soft_overlap_ratio": test.soft_overlap_ratio}
    if context["discharge_every"]:  # only then: the cases without it keep their point hashes
        options["discharge"] = {"dt": context["dt"], "sample_mass_g": context["mass_g"]}
    # one run in audit_every draws its audit.png (by seed index: spread over the design points);
    # every run's would cost more than the rest of cotcal's per-run work (~12 ms of ~25 ms)
    drawn = audit and test.audit_images and replicate % test.audit_every == 0
    return PointSpec(test=NAME, labels=all_labels, files=files, measure_options=options,
                     output_options={"audit": drawn}, measure_version=MEASURE_VERSION)


# ----------------------------------------------------------------------------- measurement
# ----------------------------------------------------------------------------- plan / campaign
def run_cost(case: Case) -> dict[str, Any]:
    """Cost of one run (atoms, time step, steps, wall time, disk); a strategy multiplies it by its
    runs per stage for ``cotcal plan`` (:func:`cotcal.campaign.plan_test`)."""
    test = test_config(case)
    mat = case.materials[test.material]
    counts = size_counts(case, test)
    atoms = sum(c.count for c in counts)
    r_min = min(c.radius for c in counts if c.count)
    r_max = max(c.radius for c in counts if c.count)
    t_r = physics.rayleigh_time(r_min, mat)
    dt = test.timestep_fraction * t_r
    steps = math.ceil(test.max_time / dt)  # max_time covers the pour and the settling
    k_max = test.factors.cohesion_energy_density[1]
    rest = cohesion.resting_overlap_ratio(k_max, r_max, mat.density, pair_e_star(case, test))
    speed = physics.free_fall_speed(test.outlet_height + test.funnel_height, test.gravity)
    impact = physics.impact_overlap(r_max, speed, mat, case.materials[test.plate])
    return {
        "atoms": atoms,
        "rayleigh_time_s": t_r, "timestep_s": dt, "steps_per_run": steps,
        "shear_modulus_pa": mat.shear_modulus,
        # pair contact at the largest k of the range, largest sphere (δ = 2·R·ratio)
        "resting_overlap_mm": 2 * r_max * rest * 1e3,
        "impact_overlap_mm": impact * 1e3,
        # measured: start-up 0.06 s (singleton MPI settings) + parse, measure, audit PNG ~0.03 s;
        # a step costs ~12 µs + ~0.25 µs per atom (12 spheres: ~15 µs, campaign mean 0.17–0.25 s
        # a run with 2 cores busy; 1158 spheres: ~0.3 ms, 8–11 s a run alone); most heaps
        # settle in a third of max_time
        "est_wall_s_per_run": 0.09 + (12e-6 + 0.25e-6 * atoms) * steps / 3,
        "disk_mb_per_run": 0.26,
    }
