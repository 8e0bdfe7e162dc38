"""Vibrating-spreading validation (paper section 3, Fig. 16, Table 12).

4 kg of mixture (97.81 % stalk clumps, 2.19 % residue spheres; :mod:`spread_mixture`) is
generated in a 700 × 700 mm factory above a vibrating open box, falls in, and is vibrated out of
the box over an inclined baffle onto a conveyor belt. Response: η = m1 / m (Eq. 18), the mass of
residues exposed on the material surface over the total residue mass.

Machine (the paper gives only factory, amplitude, frequency, baffle angle, belt speed and box
inclination 0°; every other number is a case-file choice, see ``[tests.spread]``):

- *box*: open-topped, no front wall, floor ``floor_height`` above the belt, outlet lip at x = 0;
  it vibrates with ``fix move/mesh wiggle`` of ``vibration_amplitude`` along
  ``vibration_angle_deg`` above horizontal towards the outlet (purely vertical vibration conveys
  nothing, notes section 11).
- *metering gate* (``gate_gap`` > 0): a vertical plate across the box, ``trough_length`` before
  the lip, ``gate_gap`` above the floor; part of the box mesh, so it vibrates with it. Behind it
  the box is a hopper (the factory sits over it), in front of it a trough. The case sets gap and
  trough from the single-layer criterion (``[tests.spread]`` comments).
- *baffle*: a plate hinged at the lip, sloping down at the condition's angle, vibrating with
  the box, with low side walls.
- *belt*: a static mesh with ``surface_vel`` (a mesh cannot both move and carry a surface
  velocity), with side skirts; a walled catch tray under everything keeps every particle in the
  domain, so particles that leave on the belt (past its end) or spill are counted, never
  silently deleted. A drop of the atom count is therefore a failure (``balance.txt``), and the
  deck prints no ``Atoms`` thermo column (the runner's generic loss check stays out of the way).
- All four meshes share ONE ``wall/gran`` fix (LIGGGHTS allows a single mesh wall fix).

Protocol: fill (box at rest) → vibrate in chunks until the box and baffle hold less than
``empty_stalk_fraction`` of the stalk mass and no residue (or ``max_vibration_time``) → vibration
off, ``settle_time`` with the belt running → final frame.

Exposure (:func:`cotcal.analysis.surface.exposed_fraction`): every sphere whose centre is in the
belt zone is rasterised from above on a ``pixel`` grid; a residue on the belt is *exposed* when at
least ``visible_threshold`` (default 50 %) of its own disc is the top-most surface. η is the
exposed residue mass over ALL residue mass of the run (residues still in the box, past the belt
end or spilled count as not exposed, and are reported).

How the material was laid (:func:`spreading_figures`, definitions in
:mod:`cotcal.analysis.spreading`): areal density on the belt (kg/m², strip and mass-weighted
cells), stalk layers (over one close-packed layer of the model stalks, 5.34 kg/m²), top-view
coverage, and the 5–95 % discharge time of the stalk mass from box + baffle.

Cost: the stalk modulus (1.86 GPa) sets a µs time step. ``stalk_youngs_modulus_scale`` < 1 is an
opt-in reduction; it is written into every results row and summary.json, and the campaign warns.
MPI is refused: parallel insertion silently loses atoms and multisphere gains nothing on np2
(notes section 11); replicates run as separate serial jobs (``--jobs``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from cotcal import __version__, meshes, physics
from cotcal.analysis.spreading import layer_density
from cotcal.config import Case, Material, SpreadCondition, SpreadTest, case_path
from cotcal.errors import ConfigError
from cotcal.render import render_deck
from cotcal.seeds import primes_from
from cotcal.vtests.spread_machine import machine, machine_meshes
from cotcal.vtests.spread_measure import measure  # noqa: F401 - the registry contract: spread.measure()
from cotcal.vtests.spread_mixture import Mixture, build_mixture, multisphere_file_text
from cotcal.workspace import PointSpec

NAME = "spread"


TEMPLATE = "spread.liggghts.j2"


RESPONSES = ("exposed_fraction_pct",)


#: Cost model of `plan`, measured on this project's 2-core machine with the cotton case (7191
#: atoms, one run alone): 0.12 µs per atom-step at stalk E = 1e7 Pa (17 s of wall time per
#: simulated second) and 0.075 µs at the paper's 1.86e9 Pa (150 s per simulated second; stiffer
#: contacts are fewer). Cost per atom-step = COST_PER_ATOM_STEP_S · (E / 1e7)^COST_E_EXPONENT.
#: Two runs sharing the 2 cores with other work took 1.7× longer each (12-run campaign: 250 s per
#: run, 28.9 s per simulated second). The 2 kg metered machine (3577 atoms), full campaign of 66
#: runs on 2 jobs: 196 s per run at 1e7 Pa (12.7 s per simulated second), 464 s at 1e8 Pa; plan
#: at the measured typical vibration time: 2.23 h against 1.97 h of LIGGGHTS wall / 2 measured.
COST_PER_ATOM_STEP_S = 0.12e-6


COST_E_EXPONENT = -0.09


STARTUP_S = 5.0


#: Wall time of one run when the machine's cores all run one each, over its time alone (measured
#: here: ~105 s alone, ~150 s two at a time on 2 cores; memory bandwidth is shared).
PARALLEL_SLOWDOWN = 1.45


DUMP_BYTES_PER_ATOM = 120


BALANCE_INTERVAL_S = 0.1


def test_config(case: Case) -> SpreadTest:
    return case.section("spread")


def stalk_material(case: Case, test: SpreadTest) -> Material:
    """The stalk material as simulated: E multiplied by ``stalk_youngs_modulus_scale``."""
    paper = case.materials[test.stalk]
    return paper.model_copy(
        update={"youngs_modulus": paper.youngs_modulus * test.stalk_youngs_modulus_scale})


def mixture(case: Case, test: SpreadTest) -> Mixture:
    return build_mixture(test, case.materials[test.stalk], case.materials[test.residue])


def timestep(case: Case, test: SpreadTest) -> tuple[float, float]:
    """(dt, smallest Rayleigh time), s: over the smallest scaled stalk and residue spheres."""
    smin = min(test.size_scales)
    t_stalk = physics.rayleigh_time(test.stalk_sphere_diameter * smin / 2,
                                    stalk_material(case, test))
    d_res = min(r.diameter for r in test.residue_sizes) * smin
    t_res = physics.rayleigh_time(d_res / 2, case.materials[test.residue])
    t_r = min(t_stalk, t_res)
    return test.timestep_fraction * t_r, t_r


def run_seed(test: SpreadTest, replicate: int) -> int:
    """Replicate k uses the same seed in every condition (same mixture and packing: the
    conditions are compared on common random numbers)."""
    return test.seed + replicate


def deck_context(case: Case, test: SpreadTest, condition: SpreadCondition, mix: Mixture,
                 seed: int, *, dump_interval: float) -> dict[str, Any]:
    """Template variables of one spread run (SI)."""
    m = machine(test, condition)
    dt, _ = timestep(case, test)
    stalk = stalk_material(case, test)
    residue = case.materials[test.residue]
    wall = case.materials[test.wall]
    names = (test.stalk, test.residue, test.wall)

    def matrix(attr: str) -> list[str]:
        values = []
        for i in range(3):
            for j in range(3):
                a, b = names[i], names[j]
                if i == j == 2:  # wall-wall never touches
                    a = test.stalk
                values.append(f"{getattr(case.pair(a, b), attr):.10g}")
        return values

    if seed * 10_000 > 2_000_000_000:
        raise ConfigError(f"tests.spread.seed {seed} too large (seeds must stay below 2^31)")
    templates = [t for t in mix.templates if t.count > 0]
    # longest clumps first: they need the most room in the factory
    templates.sort(key=lambda t: (t.kind != "stalk", -t.length))
    seeds = primes_from(10_007 + 10_000 * seed, 3 * len(templates))
    items = []
    for i, t in enumerate(templates):
        items.append({"kind": t.kind, "n_spheres": t.n_spheres, "scale": t.scale,
                      "count": t.count, "diameter": t.sphere_diameter,
                      "file": f"stalk{t.n_spheres}.ms", "seeds": seeds[3 * i:3 * i + 3]})
    # every phase is a whole number of balance intervals, so balance.txt has a row at the end of
    # each phase and at the final frame
    every = max(1, round(BALANCE_INTERVAL_S / dt))

    def steps_of(seconds: float) -> int:
        return max(1, round(seconds / (every * dt))) * every  # within half an interval

    fill_steps = steps_of(test.fill_time)
    chunk_steps = steps_of(test.check_interval)
    a = math.radians(test.vibration_angle_deg)
    return {
        "version": __version__, "condition": condition.name, "seed": seed,
        "frequency": condition.frequency_hz, "baffle_deg": condition.baffle_angle_deg,
        "box_x0": m.box_x0, "floor_z": m.floor_z, "tip_x": m.tip_x, "belt_x0": m.belt_x0,
        "belt_x1": m.belt_x1, "catch_z": m.catch_z, "belt_speed": test.belt_speed,
        "domain": m.domain, "factory": [f"{v:.10g}" for v in m.factory],
        "factory_size": test.factory_size,
        "skin": test.neighbor_skin, "wall": test.wall,
        "E": [f"{v:.10g}" for v in (stalk.youngs_modulus, residue.youngs_modulus,
                                     wall.youngs_modulus)],
        "stalk_E_scale": test.stalk_youngs_modulus_scale,
        "stalk_E_paper": case.materials[test.stalk].youngs_modulus,
        "nu": [f"{v:.10g}" for v in (stalk.poisson_ratio, residue.poisson_ratio,
                                      wall.poisson_ratio)],
        "restitution": matrix("restitution"), "friction": matrix("static_friction"),
        "rolling": matrix("rolling_friction"), "cohesion": matrix("cohesion_energy_density"),
        "rolling_model": test.rolling_model, "dt": dt, "gravity": test.gravity,
        "stalk_density": stalk.density, "residue_density": residue.density,
        "templates": items, "insert_every": fill_steps,
        **{k: [f"{v:.10g}" for v in vals] for k, vals in m.zones().items()},
        "balance_every": every,
        "thermo_every": chunk_steps,
        "dump_every": steps_of(dump_interval),
        "fill_steps": fill_steps, "chunk_steps": chunk_steps,
        "max_chunks": math.ceil(test.max_vibration_time / test.check_interval),
        "min_vib_end_step": fill_steps + math.ceil(test.min_vibration_time / dt),
        "settle_steps": steps_of(test.settle_time) if test.settle_time > 0 else every,
        "empty_mass": test.empty_stalk_fraction * mix.stalk_mass,
        "amplitude": test.vibration_amplitude, "stroke_deg": test.vibration_angle_deg,
        "wiggle": (test.vibration_amplitude * math.cos(a), test.vibration_amplitude * math.sin(a)),
        "period": 1.0 / condition.frequency_hz,
    }


def make_point(case: Case, condition: SpreadCondition, replicate: int, *,
               series: bool = False, check: tuple[str, str] | None = None) -> PointSpec:
    """One simulation: deck, meshes, clump files; ``series`` dumps densely for ParaView;
    ``check`` = (kind, variant name) labels a run of :mod:`cotcal.vtests.spread_checks`."""
    test = test_config(case)
    mix = mixture(case, test)
    seed = run_seed(test, replicate)
    interval = test.series_interval if series else test.dump_interval
    context = deck_context(case, test, condition, mix, seed, dump_interval=interval)
    m = machine(test, condition)
    files = {"in.liggghts": render_deck(TEMPLATE, context)}
    for name, mesh in machine_meshes(test, m).items():
        files[f"{name}.stl"] = meshes.stl_text(mesh)
    for item in context["templates"]:
        if item["kind"] == "stalk":
            files[item["file"]] = multisphere_file_text(item["n_spheres"],
                                                        test.stalk_sphere_diameter)
    labels = {"condition": condition.name, "freq_hz": condition.frequency_hz,
              "baffle_deg": condition.baffle_angle_deg, "replicate": replicate, "seed": seed,
              "stalk_E_scale": test.stalk_youngs_modulus_scale, "series": series}
    if check is not None:
        labels["check"], labels["variant"] = check
    options = {
        "zones": m.zones(), "dt": context["dt"],
        "expected_atoms": mix.atoms, "expected_residues": sum(
            t.count for t in mix.of_kind("residue")),
        "expected_stalk_mass": mix.stalk_mass, "expected_residue_mass": mix.residue_mass,
        "visible_threshold": test.visible_threshold, "pixel": test.pixel,
        "belt_width": test.box_size[1],
        "layer_density": layer_density(test.stalk_sphere_diameter,
                                       case.materials[test.stalk].density),
        "max_vibration_time": test.max_vibration_time,
        "fill_time": context["fill_steps"] * context["dt"],
        "title": f"{condition.name}: {condition.frequency_hz:g} Hz, baffle "
                 f"{condition.baffle_angle_deg:g}°, replicate {replicate}",
    }
    return PointSpec(test=NAME, labels=labels, files=files, measure_options=options)


def _plan_row(case: Case, name: str, runs: int) -> dict[str, Any]:
    test = test_config(case)
    mix = mixture(case, test)
    dt, t_r = timestep(case, test)
    stalk = stalk_material(case, test)
    wall = case.materials[test.wall]
    sim_max = test.fill_time + test.max_vibration_time + test.settle_time
    sim_typical = test.fill_time + min(test.typical_vibration_time or test.max_vibration_time,
                                       test.max_vibration_time) + test.settle_time
    r = test.stalk_sphere_diameter / 2
    height = test.factory_gap + test.factory_size[2]

    def cost(sim_time: float) -> float:
        return STARTUP_S + math.ceil(sim_time / dt) * mix.atoms * COST_PER_ATOM_STEP_S \
            * (stalk.youngs_modulus / 1e7) ** COST_E_EXPONENT

    return {
        "setup": name, "atoms": mix.atoms, "runs": runs,
        "rayleigh_time_s": t_r, "timestep_s": dt, "steps_per_run": math.ceil(sim_typical / dt),
        "shear_modulus_pa": stalk.shear_modulus,
        "resting_overlap_mm": physics.resting_overlap(r, stalk, wall) * 1e3,
        "impact_overlap_mm": physics.impact_overlap(
            r, physics.free_fall_speed(height, test.gravity), stalk, wall) * 1e3,
        "est_wall_s_per_run": cost(sim_typical), "est_wall_s_per_run_max": cost(sim_max),
        "parallel_slowdown": PARALLEL_SLOWDOWN,
        "disk_mb_per_run": ((sim_max / test.dump_interval + 2) * mix.atoms
                            * DUMP_BYTES_PER_ATOM) / 1e6 + 0.5,
        "stalk_E_scale": test.stalk_youngs_modulus_scale,
        "sim_time_typical_s": sim_typical, "sim_time_max_s": sim_max,
        "timeout_s": test.timeout_s or case.liggghts.timeout_s,
    }


@dataclass(frozen=True)
class CheckRuns:
    """One of the full mode's checks on the validation itself: ``runs`` seeds (0..n−1, the main
    campaign's) of ``case`` (a variant of the campaign's case) at ``condition``."""

    kind: str          # "sensitivity" | "second_value" | "modulus"
    name: str          # the variant's name (results.csv `variant`)
    label: str         # its column in `cotcal plan`
    case: Case
    condition: SpreadCondition
    runs: int


def modulus_check_applies(test: SpreadTest) -> bool:
    """A stiffer stalk than the case's own is asked for (else there is nothing to check)."""
    mod = test.modulus_check
    return mod is not None and mod.stalk_youngs_modulus_scale > test.stalk_youngs_modulus_scale


def check_runs(case: Case) -> list[CheckRuns]:
    """The sensitivity variants, the second values and the stiff stalk of ``[tests.spread]``,
    each as its variant
    case (:func:`cotcal.config.case_with`; a bad override is a ConfigError naming the variant)."""
    from cotcal.config import case_with

    test = test_config(case)
    where = f"{case_path(case)}: tests.spread"
    by_name = {c.name: c for c in test.conditions}
    out = []
    for kind, block in (("sensitivity", test.sensitivity), ("second_value", test.second_value)):
        for v in block.variants if block is not None else ():
            vcase = case_with(case, v.overrides, source=f"{where}.{kind} variant `{v.name}`")
            out.append(CheckRuns(kind, v.name, v.name, vcase, by_name[block.condition],
                                 block.replicates or test.replicates))
    if modulus_check_applies(test):
        mod = test.modulus_check
        scale = mod.stalk_youngs_modulus_scale
        vcase = case_with(case, {"tests.spread.stalk_youngs_modulus_scale": scale,
                                 "tests.spread.modulus_check": None},
                          source=f"{where}.modulus_check")
        out.append(CheckRuns("modulus", f"stalk_E_scale_{scale:g}", f"E×{scale:g}", vcase,
                             by_name[mod.condition], mod.replicates))
    return out


def level_case(case: Case, value: float) -> Case:
    """The case with the protocol's identified parameter at ``value``
    (:mod:`cotcal.vtests.spread_identify`)."""
    from cotcal.config import case_with

    ident = test_config(case).identification
    return case_with(case, {f"tests.spread.{ident.parameter}": value},
                     source=f"{case_path(case)}: tests.spread.identification")


def plan(case: Case) -> list[dict[str, Any]]:
    """Cost estimate for ``cotcal plan``: one column per condition, then the full mode's checks
    (sensitivity variants, stiff stalk). ``est_wall_s_per_run`` assumes the typical vibration
    time (``typical_vibration_time``, measured), ``…_max`` the cap (``max_vibration_time``)."""
    test = test_config(case)
    rows = [_plan_row(case, cond.name, test.replicates) for cond in test.conditions]
    ident = test.identification
    if ident is not None:  # the protocol's first stage (its cost at the middle level)
        middle = level_case(case, ident.levels[len(ident.levels) // 2])
        rows.insert(0, _plan_row(middle, f"identify on {ident.condition}",
                                 len(ident.levels) * ident.replicates))
    return rows + [_plan_row(c.case, c.label, c.runs) for c in check_runs(case)]
