"""Case-defined virtual tests (``[tests.custom.<name>]``, schema in :mod:`cotcal.config.custom`).

The test is written in the case file and a Jinja template beside it, not in cotcal: this module
is the one generic virtual test that renders that template with the case's materials and pairs,
writes its meshes, and measures its responses with the extractor library
(:mod:`cotcal.analysis.extractors`). A point is an ordinary :class:`~cotcal.workspace.PointSpec`
(test ``custom.<name>``), so it gets the hash-named run directory, resume, failure records,
``cotcal plan`` and ``cotcal simulate`` of every built-in test.

:func:`deck_context` lists the variables a template gets. The measurement reads the run's files
(``log.liggghts``, the dumps the responses name) once each and hands the parsed data to the
extractors; ``extractor = "python"`` calls ``entry(run, **settings)`` with a :class:`RunOutputs`.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import math
from pathlib import Path
from typing import Any

import numpy as np

from cotcal import __version__, meshes, physics
from cotcal.analysis.extractors import EXTRACTORS, PYTHON
from cotcal.config import Case, CustomTest, case_path
from cotcal.errors import ConfigError, CotcalError, MeasurementError, ParseError
from cotcal.parsers.log import LogData, deck_timestep, read_log
from cotcal.render import render_file
from cotcal.seeds import seed_block
from cotcal.workspace import PointSpec

PREFIX = "custom."
#: Contact values LIGGGHTS gets for a pair of two wall materials (walls never touch each other).
WALL_PAIR = {"restitution": 0.5, "static_friction": 0.0, "rolling_friction": 0.0,
             "cohesion_energy_density": 0.0}


def section(case: Case, name: str) -> CustomTest:
    """``[tests.custom.<name>]`` of ``case``, or a ConfigError listing the case's custom tests."""
    name = name.removeprefix(PREFIX)
    try:
        return case.tests.custom[name]
    except KeyError:
        known = ", ".join(case.tests.custom) or "none"
        raise ConfigError(f"{case_path(case)}: no [tests.custom.{name}] section (case-defined "
                          f"tests of this case: {known})") from None


def _pair_values(case: Case, test: CustomTest, a: str, b: str) -> dict[str, float]:
    if a in test.wall_materials and b in test.wall_materials:
        for key in (f"{a}-{b}", f"{b}-{a}"):
            if key in case.pairs:
                break
        else:
            return dict(WALL_PAIR)
    pair = case.pair(a, b)
    return {k: float(getattr(pair, k)) for k in WALL_PAIR}


def size_classes(case: Case, test: CustomTest) -> dict[str, list[dict[str, float]]]:
    """Size classes per particle material: diameter, radius, mass_fraction, density, mass (SI)."""
    out = {}
    for material in test.particle_materials:
        mat = case.materials[material]
        classes = test.sizes or mat.sizes
        out[material] = [{"diameter": s.diameter, "radius": s.diameter / 2,
                          "mass_fraction": s.mass_fraction, "density": mat.density,
                          "mass": physics.sphere_mass(s.diameter / 2, mat.density)}
                         for s in classes]
    return out


def timestep(case: Case, test: CustomTest) -> tuple[float, float]:
    """(Rayleigh time of the smallest sphere, ``timestep_fraction`` of it), s."""
    smallest = min((c["radius"], m) for m, cs in size_classes(case, test).items() for c in cs)
    t_r = physics.rayleigh_time(smallest[0], case.materials[smallest[1]])
    return t_r, test.timestep_fraction * t_r


def deck_context(case: Case, name: str, replicate: int = 0) -> dict[str, Any]:
    """The variables of the template of ``[tests.custom.<name>]`` for one replicate.

    - ``values``: the section's ``values`` table; ``test``, ``replicate``, ``version``;
    - ``seeds``: ``seeds_per_run`` distinct primes > 10000, fixed by the replicate number (every
      random fix of a LIGGGHTS deck needs its own);
    - ``type_names`` (particle materials, then wall materials), ``ntypes``, ``type_of``
      (material → LIGGGHTS type), ``particle_types``, ``wall_types``;
    - per type, for ``property/global … peratomtype``: ``E``, ``nu``, ``density``; per type
      pair, flattened row by row for ``peratomtypepair``: ``restitution``, ``friction``,
      ``rolling``, ``cohesion`` (two wall materials that never touch get restitution 0.5 and
      zeros);
    - ``materials`` (name → youngs_modulus, poisson_ratio, density, shear_modulus, label),
      ``pairs`` ("a-b" and "b-a" → restitution, static_friction, rolling_friction,
      cohesion_energy_density);
    - ``sizes`` (size classes of the first particle material: diameter, radius, mass_fraction,
      density, mass), ``sizes_of`` (per particle material), ``r_min``, ``r_max``;
    - ``rayleigh_time`` of the smallest sphere and ``dt`` = ``timestep_fraction`` of it, s;
    - ``meshes``: the STL file names in the run directory;
    - ``COMPLETION_MARKER``, which the deck must print last.
    """
    test = section(case, name)
    names = test.type_names()
    matrix = {key: [] for key in WALL_PAIR}
    for a in names:
        for b in names:
            values = _pair_values(case, test, a, b)
            for key in WALL_PAIR:
                matrix[key].append(values[key])
    pairs = {}
    for i, a in enumerate(names):
        for b in names[i:]:
            if not (a in test.wall_materials and b in test.wall_materials):
                pairs[f"{a}-{b}"] = pairs[f"{b}-{a}"] = _pair_values(case, test, a, b)
    sizes = size_classes(case, test)
    radii = [c["radius"] for cs in sizes.values() for c in cs]
    rayleigh, dt = timestep(case, test)
    mats = {n: {"youngs_modulus": m.youngs_modulus, "poisson_ratio": m.poisson_ratio,
                "density": m.density, "shear_modulus": m.shear_modulus, "label": m.label}
            for n, m in case.materials.items()}
    return {
        "version": __version__, "test": name.removeprefix(PREFIX), "replicate": replicate,
        "seeds": seed_block(replicate, test.seeds_per_run) if test.seeds_per_run else [],
        "values": dict(test.values),
        "type_names": names, "ntypes": len(names),
        "type_of": {n: i + 1 for i, n in enumerate(names)},
        "particle_types": list(range(1, len(test.particle_materials) + 1)),
        "wall_types": list(range(len(test.particle_materials) + 1, len(names) + 1)),
        "E": [case.materials[n].youngs_modulus for n in names],
        "nu": [case.materials[n].poisson_ratio for n in names],
        "density": [case.materials[n].density for n in names],
        "restitution": matrix["restitution"], "friction": matrix["static_friction"],
        "rolling": matrix["rolling_friction"], "cohesion": matrix["cohesion_energy_density"],
        "materials": mats, "pairs": pairs,
        "sizes": sizes[test.particle_materials[0]], "sizes_of": sizes,
        "r_min": min(radii), "r_max": max(radii),
        "rayleigh_time": rayleigh, "dt": dt,
        "meshes": sorted(test.meshes),
    }


def parameters(case: Case, name: str) -> dict[str, float]:
    """The numbers a run of ``[tests.custom.<name>]`` depends on, for a summary: every contact
    property of its pairs that can touch (``<a>-<b>.<property>``, the case's spelling) and its
    numeric ``values`` (``values.<key>``)."""
    test = section(case, name)
    out: dict[str, float] = {}
    names = test.type_names()
    for i, a in enumerate(names):
        for b in names[i:]:
            if a in test.wall_materials and b in test.wall_materials:
                continue
            key = f"{a}-{b}" if f"{a}-{b}" in case.pairs else f"{b}-{a}"
            for prop, value in _pair_values(case, test, a, b).items():
                out[f"{key}.{prop}"] = value
    for key, value in test.values.items():
        if isinstance(value, int | float) and not isinstance(value, bool):
            out[f"values.{key}"] = float(value)
    return out


def _files(case: Case, name: str, test: CustomTest, context: dict) -> dict[str, str]:
    base = Path(case_path(case)).parent
    where = f"{case_path(case)}: tests.custom.{name}.template = {test.template!r}"
    files = {"in.liggghts": render_file(base / test.template, context, where)}
    for mesh, spec in test.meshes.items():
        if isinstance(spec, str):
            try:
                files[mesh] = (base / spec).read_text()
            except (OSError, UnicodeDecodeError) as err:
                raise ConfigError(f"{case_path(case)}: tests.custom.{name}.meshes.{mesh} = "
                                  f"{spec!r}: cannot read it as ASCII STL ({err})") from None
        else:
            files[mesh] = meshes.stl_text(meshes.generated_mesh(spec))
    for response in test.responses.values():
        settings = response.settings()
        module = settings.get("entry", ":").split(":")[0]
        if settings["extractor"] == PYTHON and module.endswith(".py"):
            files[Path(module).name] = (base / module).read_text()  # in the hash and the run dir
    return files


def make_point(case: Case, name: str, *, phase: str, replicate: int = 0,
               labels: dict[str, Any] | None = None) -> PointSpec:
    """One run of ``[tests.custom.<name>]`` (replicate = which seeds)."""
    name = name.removeprefix(PREFIX)
    test = section(case, name)
    context = deck_context(case, name, replicate)
    responses = {}
    for key, response in test.responses.items():
        settings = response.settings()
        if settings["extractor"] == PYTHON and settings["entry"].split(":")[0].endswith(".py"):
            module, function = settings["entry"].split(":")
            settings["entry"] = f"{Path(module).name}:{function}"
        responses[key] = settings
    options = {"responses": responses, "lost_particles": test.lost_particles}
    all_labels = {"phase": phase, "replicate": replicate,
                  "seed": context["seeds"][0] if context["seeds"] else 0, **(labels or {})}
    return PointSpec(test=PREFIX + name, labels=all_labels,
                     files=_files(case, name, test, context), measure_options=options)


# ----------------------------------------------------------------------------- measurement
class RunOutputs:
    """A finished run's outputs, each parsed once: what a ``python`` extractor gets.

    ``dir`` (Path), ``log`` (:class:`~cotcal.parsers.log.LogData`), ``dt`` (the deck's time step,
    s, from the echoed ``timestep`` command), ``last_frame(name)`` (a
    :class:`~cotcal.parsers.dump.Snapshot`), ``frames(name)`` (every frame) and
    ``times(name)`` (their simulated times, s).
    """

    def __init__(self, run_dir: Path, log: LogData):
        self.dir = Path(run_dir)
        self.log = log
        self._last: dict[str, Any] = {}
        self._frames: dict[str, list] = {}
        self.warnings: list[str] = []

    @property
    def dt(self) -> float:
        dt = deck_timestep(self.log.text)
        if dt is None:
            raise ParseError(f"{self.dir}/log.liggghts: no `timestep` command echoed (run with "
                             "-echo log, as cotcal does); frame times need it")
        return dt

    def last_frame(self, name: str = "final.dump"):
        from cotcal.parsers.dump import read_last_frame

        if name not in self._last:
            frame, warnings = read_last_frame(self.dir / name)
            self.warnings += warnings
            self._last[name] = frame
        return self._last[name]

    def frames(self, name: str) -> list:
        from cotcal.parsers.dump import iter_dump

        if name not in self._frames:
            self._frames[name] = list(iter_dump(self.dir / name, warnings=self.warnings))
        return self._frames[name]

    def times(self, name: str) -> np.ndarray:
        return np.array([f.timestep for f in self.frames(name)], float) * self.dt


def _python_function(entry: str, run_dir: Path):
    module_name, function = entry.split(":")
    try:
        if module_name.endswith(".py"):
            path = Path(run_dir) / module_name
            key = "cotcal_custom_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
            spec = importlib.util.spec_from_file_location(key, path)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
        return getattr(module, function)
    except (ImportError, AttributeError, OSError, SyntaxError) as err:
        raise MeasurementError(f"python extractor {entry!r} cannot be loaded: "
                               f"{type(err).__name__}: {err}") from None


def _extract(settings: dict, outputs: RunOutputs, warnings: list[str]) -> float:
    name = settings["extractor"]
    rest = {k: v for k, v in settings.items() if k != "extractor"}
    if name == PYTHON:
        function = _python_function(rest.pop("entry"), outputs.dir)
        try:
            return function(outputs, **rest)
        except CotcalError:
            raise
        except Exception as err:  # the user's code: its failure fails the run, with the reason
            raise MeasurementError(f"{type(err).__name__}: {err}") from None
    extractor = EXTRACTORS[name]
    if extractor.needs == "log":
        return extractor.function(outputs.log, warnings, **rest)
    dump = rest.pop("dump")
    if extractor.needs == "frame":
        return extractor.function(outputs.last_frame(dump), warnings, **rest)
    return extractor.function(outputs.frames(dump), outputs.times(dump), warnings, **rest)


def _check_atoms(log: LogData) -> list[str]:
    counts = [np.asarray(run[k], float) for run in log.runs for k in run if k.lower() == "atoms"]
    if not counts:
        return ["no thermo `atoms` column: particles lost from the box cannot be detected "
                "(add atoms to thermo_style custom)"]
    series = np.concatenate(counts)
    peak, last = int(series.max()), int(series[-1])
    if last < peak:
        raise MeasurementError(
            f"{peak - last} of {peak} particles were lost (left the box: LIGGGHTS deletes them "
            "silently); enlarge the box or close it, or set lost_particles = \"allow\" if the "
            "deck deletes particles on purpose")
    return []


def measure(run_dir: Path, options: dict, log: LogData | None = None) -> tuple[dict[str, float], list[str]]:
    """Responses of one finished run: every response's extractor on the parsed outputs."""
    run_dir = Path(run_dir)
    if log is None:
        log = read_log(run_dir / "log.liggghts")
    warnings = _check_atoms(log) if options.get("lost_particles", "fail") == "fail" else []
    outputs = RunOutputs(run_dir, log)
    responses: dict[str, float] = {}
    for key, settings in options["responses"].items():
        try:
            value = _extract(settings, outputs, warnings)
        except (MeasurementError, ParseError) as err:
            raise type(err)(f"response {key!r} ({settings['extractor']}): {err}") from None
        if isinstance(value, bool) or not isinstance(value, int | float | np.number):
            raise MeasurementError(f"response {key!r} ({settings['extractor']}): returned "
                                   f"{type(value).__name__}, expected a number")
        responses[key] = float(value)
    return responses, list(dict.fromkeys(warnings + outputs.warnings))  # each once


# ----------------------------------------------------------------------------- plan
def plan(case: Case, name: str) -> list[dict[str, Any]]:
    """One row for ``cotcal plan``: runs, time step and, when the section gives
    ``expected_particles`` and ``simulated_time``, steps, wall time and disk (NaN otherwise)."""
    name = name.removeprefix(PREFIX)
    test = section(case, name)
    rayleigh, dt = timestep(case, test)
    atoms = test.expected_particles
    steps = math.ceil(test.simulated_time / dt) if test.simulated_time else None
    # ~12 µs a step plus ~0.7 µs per atom-step, 0.09 s start-up: packed beds have more contacts
    # than the repose heap's 0.25 µs (measured: 0.6-0.7 µs of CPU per atom-step in the
    # 1869-sphere poured-density run of cases/examples/sesbania-bench)
    wall = 0.09 + (12e-6 + 0.7e-6 * atoms) * steps if atoms and steps else math.nan
    return [{"setup": name, "atoms": atoms if atoms else math.nan,
             "runs": 1 if test.seeds_per_run == 0 else test.replicates,
             "rayleigh_time_s": rayleigh, "timestep_s": dt,
             "steps_per_run": steps if steps else math.nan, "est_wall_s_per_run": wall,
             # deck, meshes, log and one dump frame of ~90 bytes a particle
             "disk_mb_per_run": 0.1 + 90e-6 * atoms if atoms else math.nan}]


class CaseDefinedTest:
    """The registry's face of ``[tests.custom.<name>]`` (:func:`cotcal.vtests.get_test`): the
    same contract as a test module (``NAME``, ``measure``, ``plan``, ``make_point``)."""

    measure = staticmethod(measure)

    def __init__(self, name: str):
        self.NAME = PREFIX + name.removeprefix(PREFIX)

    def responses(self, case: Case) -> tuple[str, ...]:
        return tuple(section(case, self.NAME).responses)

    def plan(self, case: Case) -> list[dict[str, Any]]:
        return plan(case, self.NAME)

    def make_point(self, case: Case, **kwargs) -> PointSpec:
        return make_point(case, self.NAME, **kwargs)
