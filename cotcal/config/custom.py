"""Schema of a case-defined virtual test, ``[tests.custom.<name>]``: a deck template beside the case
file, its meshes, the values it needs and the responses to extract (issue #24, item 2).

```toml
[tests.custom.poured_density]
description = "poured bulk density in a 30 mm cup"
template = "poured_density.liggghts.j2"     # Jinja, beside this case file
particle_materials = ["sesbania"]           # LIGGGHTS atom types 1, 2, … in this order
wall_materials = ["steel"]                  # then these
replicates = 3                              # runs of `cotcal simulate` (seeds differ)
seeds_per_run = 5                           # primes the deck gets as {{ seeds[i] }}
[tests.custom.poured_density.values]        # anything else the deck needs: {{ values.<key> }}
cup_radius = 0.015
[tests.custom.poured_density.meshes]        # run-directory file -> STL beside the case, or generated
"cup.stl" = { generator = "cylinder", radius = "values.cup_radius", height = 0.03, closed_bottom = true }
[tests.custom.poured_density.responses.bulk_density_kg_m3]   # result column -> extractor, settings
extractor = "bulk_density"
region = { shape = "cylinder", center = [0, 0], radius = "values.cup_radius", span = [0, 0.03] }
```

A setting of a mesh or a response written ``"values.<key>"`` takes that entry of ``values``, so
one ``--set tests.custom.<name>.values.<key>=…`` changes the deck, the mesh and the extractor
together. The deck's variables are listed in :func:`cotcal.vtests.custom.deck_context`; the
extractors in :mod:`cotcal.analysis.extractors`. Files are checked when the case is loaded
(:func:`check_custom_files`): the template exists and parses, the STL files exist.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, field_validator, model_validator

from cotcal.config.base import Fraction, PositiveFloat, _Strict
from cotcal.config.materials import SizeClass
from cotcal.errors import ConfigError

#: Built-in test names a case-defined test may not take (the CLI would not know which is meant).
BUILT_IN = ("drop", "incline", "roll", "repose", "spread", "custom")
NAME_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9_-]*$")
REFERENCE = "values."

Value = bool | int | float | str | list[bool | int | float | str]


class ResponseSpec(_Strict):
    """One response: ``extractor`` plus that extractor's settings (checked against its
    declaration, :func:`cotcal.analysis.extractors.check_response`)."""

    model_config = ConfigDict(extra="allow", frozen=True, strict=False)

    extractor: str = Field(description="name in cotcal.analysis.extractors.EXTRACTORS, or python")

    @model_validator(mode="after")
    def _settings(self) -> ResponseSpec:
        from cotcal.analysis.extractors import check_response

        check_response(self.model_dump())
        return self

    def settings(self) -> dict[str, Any]:
        """``extractor`` and every setting, defaults filled in (JSON-ready)."""
        from cotcal.analysis.extractors import check_response

        return check_response(self.model_dump())


def _resolve(node: Any, values: dict, where: str) -> Any:
    if isinstance(node, str) and node.startswith(REFERENCE):
        key = node[len(REFERENCE):]
        if key not in values:
            raise ValueError(f"{where} = {node!r}: the section's `values` has no key `{key}` "
                             f"(keys: {', '.join(values) or 'none'})")
        return values[key]
    if isinstance(node, dict):
        return {k: _resolve(v, values, f"{where}.{k}") for k, v in node.items()}
    if isinstance(node, list):
        return [_resolve(v, values, f"{where}[{i}]") for i, v in enumerate(node)]
    return node


class CustomTest(_Strict):
    """A virtual test written in the case file: template, materials, meshes, values, responses."""

    description: str = ""
    template: str = Field(description="Jinja template of the deck, a file beside the case file")
    particle_materials: tuple[str, ...] = Field(
        min_length=1, description="materials of the particles: LIGGGHTS types 1, 2, …")
    wall_materials: tuple[str, ...] = Field(
        (), description="materials of the walls (meshes): the next types")
    sizes: tuple[SizeClass, ...] = Field(
        (), description="size classes of the particles (default: the material's `sizes`); "
                        "only with one particle material")
    meshes: dict[str, str | dict[str, Any]] = Field(
        {}, description="run-directory file (NAME.stl) -> STL file beside the case, or "
                        "{generator = ..., settings}")
    values: dict[str, Value] = Field({}, description="the deck's own values: {{ values.KEY }}")
    responses: dict[str, ResponseSpec] = Field(
        min_length=1, description="result column -> {extractor = ..., settings}")
    replicates: Annotated[int, Field(ge=1)] = Field(
        1, description="runs of `cotcal simulate` (each with its own seeds)")
    seeds_per_run: Annotated[int, Field(ge=0, le=1000)] = Field(
        4, description="distinct primes > 10000 handed to the deck as `seeds` (0: the deck draws "
                       "no random numbers, so replicates would be one run)")
    timestep_fraction: Fraction = Field(
        0.2, description="`dt` = this fraction of the Rayleigh time of the smallest sphere")
    lost_particles: Literal["fail", "allow"] = Field(
        "fail", description="fail: a run whose thermo `atoms` count drops is failed (LIGGGHTS "
                            "deletes particles that leave the box silently)")
    expected_particles: Annotated[int, Field(ge=1)] | None = Field(
        None, description="particles a run holds, for `cotcal plan`'s estimate only")
    simulated_time: PositiveFloat | None = Field(
        None, description="simulated seconds a run lasts, for `cotcal plan`'s estimate only")

    @model_validator(mode="before")
    @classmethod
    def _references(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        values = data.get("values", {}) if isinstance(data.get("values", {}), dict) else {}
        out = dict(data)
        for part in ("meshes", "responses"):
            if isinstance(data.get(part), dict):
                out[part] = _resolve(data[part], values, part)
        return out

    @field_validator("meshes")
    @classmethod
    def _meshes(cls, meshes: dict) -> dict:
        from cotcal.meshes import check_generator

        for name, spec in meshes.items():
            if not NAME_PATTERN.match(Path(name).stem) or not name.lower().endswith(".stl"):
                raise ValueError(f"mesh name {name!r}: expected NAME.stl (LIGGGHTS reads STL only; "
                                 "the deck reads it as `file NAME.stl`)")
            if isinstance(spec, str):
                if not spec.lower().endswith(".stl"):
                    raise ValueError(f"mesh {name}: {spec!r} is not an .stl file (LIGGGHTS reads "
                                     "STL only)")
            else:
                try:
                    check_generator(spec)
                except ValueError as err:
                    raise ValueError(f"mesh {name}: {err}") from None
        return meshes

    @field_validator("values")
    @classmethod
    def _value_names(cls, values: dict) -> dict:
        for key in values:
            if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", key):
                raise ValueError(f"value name {key!r}: expected a Jinja name (letters, digits, _)")
        return values

    @model_validator(mode="after")
    def _consistent(self) -> CustomTest:
        both = set(self.particle_materials) & set(self.wall_materials)
        if both:
            raise ValueError(f"{', '.join(sorted(both))} listed as both particle and wall material")
        if self.sizes and len(self.particle_materials) > 1:
            raise ValueError("`sizes` applies to a single particle material; with several, give "
                             "each material its own `sizes` in [materials]")
        if self.sizes and abs(sum(s.mass_fraction for s in self.sizes) - 1) > 1e-3:
            raise ValueError("mass fractions of `sizes` must add up to 1")
        return self

    def type_names(self) -> list[str]:
        return [*self.particle_materials, *self.wall_materials]


def check_custom_references(tests: dict[str, CustomTest], materials: dict, pairs: dict) -> None:
    """Whole-case checks: names, materials, pairs and sizes (ValueError naming the keys)."""
    for name, test in tests.items():
        where = f"tests.custom.{name}"
        if not NAME_PATTERN.match(name) or name in BUILT_IN:
            raise ValueError(f"[{where}]: test name {name!r} must start with a letter, use letters, "
                             f"digits, _ or -, and not be a built-in test ({', '.join(BUILT_IN)})")
        for role in ("particle_materials", "wall_materials"):
            for material in getattr(test, role):
                if material not in materials:
                    raise ValueError(f"{where}.{role}: {material!r} is not a material (known: "
                                     f"{', '.join(materials)})")
        for material in test.particle_materials:
            if not test.sizes and not materials[material].sizes:
                raise ValueError(f"{where}: particle material {material!r} has no `sizes`; give "
                                 f"[materials.{material}] sizes or {where}.sizes")
        walls = set(test.wall_materials)
        names = test.type_names()
        for i, a in enumerate(names):
            for b in names[i:]:
                if a in walls and b in walls:
                    continue  # two walls never touch: LIGGGHTS gets a placeholder
                if f"{a}-{b}" not in pairs and f"{b}-{a}" not in pairs:
                    raise ValueError(f"{where}: no [pairs.\"{a}-{b}\"] (every pair of its "
                                     "materials that can touch needs one, with at least "
                                     "`restitution`)")


def check_custom_files(case, path: Path) -> None:
    """The files a case's custom tests name exist beside ``path`` and parse (ConfigError naming
    the file and the key)."""
    from cotcal.render import check_template_file

    base = Path(path).parent
    for name, test in case.tests.custom.items():
        where = f"tests.custom.{name}"
        template = base / test.template
        if not template.is_file():
            raise ConfigError(f"{path}: {where}.template = {test.template!r}: no such file "
                              f"{template} (the template lives beside the case file)")
        check_template_file(template, f"{path}: {where}.template = {test.template!r}")
        for mesh, spec in test.meshes.items():
            if isinstance(spec, str) and not (base / spec).is_file():
                raise ConfigError(f"{path}: {where}.meshes.{mesh} = {spec!r}: no such file "
                                  f"{base / spec} (STL files live beside the case file)")
        for response, spec in test.responses.items():
            settings = spec.settings()
            module = settings.get("entry", ":").split(":")[0]
            if settings["extractor"] == "python" and module.endswith(".py") \
                    and not (base / module).is_file():
                raise ConfigError(f"{path}: {where}.responses.{response}.entry = "
                                  f"{settings['entry']!r}: no such file {base / module}")
