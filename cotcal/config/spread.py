"""Schema of the vibrating-spreading validation: stalk classes, working conditions, the rig."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from cotcal.config.base import Fraction, NonNegativeFloat, PositiveFloat, _ordered_range, _Strict
from cotcal.config.materials import SizeClass


class StalkClass(_Strict):
    """One stalk length class (paper Table 1): a straight chain of touching spheres."""

    length_range: tuple[PositiveFloat, PositiveFloat] = Field(
        description="class bounds (lower, upper), m; the model length is the midpoint")
    mass_fraction: Fraction = Field(description="mass fraction of the stalks in this class, 0..1")

    _ordered = field_validator("length_range")(_ordered_range)


class SpreadCondition(_Strict):
    """One working condition of the vibrating-spreading validation (paper Table 12)."""

    name: str
    frequency_hz: PositiveFloat = Field(description="vibration frequency, Hz")
    baffle_angle_deg: Annotated[float, Field(gt=0, lt=60)] = Field(
        description="baffle slope below horizontal, degrees")
    measured_exposed_pct: Annotated[float, Field(gt=0, le=100)] = Field(
        description="bench η, % (Eq. 18)")
    paper_simulated_pct: Annotated[float, Field(gt=0, le=100)] | None = Field(
        None, description="the paper's EDEM η, %, for comparison only")
    measured_source: str = ""


class SpreadVariant(_Strict):
    """A deliberately different parameter set for the sensitivity check: dotted case keys, as
    ``--set`` takes them."""

    name: str
    description: str = ""
    overrides: dict[str, float] = Field(
        min_length=1, description="dotted case key → value, e.g. "
        "{\"pairs.residue-residue.cohesion_energy_density\" = 0.0}")


class SpreadSensitivity(_Strict):
    """Can the validation tell the case's parameters from wrong ones? The variants run at one
    condition on the main campaign's seeds; each is compared with the case by paired differences."""

    condition: str = Field(description="name of the condition the variants run at")
    replicates: Annotated[int, Field(ge=2)] | None = Field(
        None, description="runs per variant (default: tests.spread.replicates)")
    variants: tuple[SpreadVariant, ...] = Field(min_length=1)


class SpreadModulusCheck(_Strict):
    """Does the stalk modulus reduction change the result? One condition at a stiffer stalk on the
    main campaign's seeds; the reduction is kept only if η and the layer density do not move
    beyond their 95 % intervals. Skipped when the case itself runs at least this stiff."""

    condition: str = Field(description="name of the condition the stiff runs use")
    stalk_youngs_modulus_scale: Annotated[float, Field(gt=0, le=1)] = Field(
        description="the stiffer scale on the stalk E (1 = the paper's modulus)")
    replicates: Annotated[int, Field(ge=2)] = Field(6, description="stiff runs (seeds 0..n-1)")


class SpreadIdentification(_Strict):
    """The protocol's one machine unknown: a ``[tests.spread]`` key identified on ONE condition
    from replicated runs at a few levels (a linear, hence monotone, fit of η and its inverse at the
    bench's η). Every other condition then runs at the identified value as a prediction."""

    parameter: str = Field(description="the [tests.spread] key identified, e.g. gate_hinge_height")
    condition: str = Field(description="name of the one condition it is identified on")
    levels: tuple[float, ...] = Field(min_length=2, description="values run, increasing")
    search_range: tuple[float, float] = Field(
        description="(low, high): the identified value must fall inside; the levels too")
    replicates: Annotated[int, Field(ge=1)] = Field(4, description="runs per level (seeds 0..n-1)")
    criterion: str = Field("", description="why this unknown, and its range (for the report)")
    when_flat: Literal["stop", "consistent_set"] = Field(
        "stop", description=(
            "what an unresolved line means. stop: nothing is predicted. consistent_set: the "
            "tested levels whose 95 % interval of η holds the bench's η (they must be adjacent "
            "levels) are the identified SET, and the predictions run at the one whose mean is "
            "nearest the bench's η; declare it before the runs"))

    _ordered = field_validator("search_range")(_ordered_range)

    @model_validator(mode="after")
    def _levels_inside(self) -> SpreadIdentification:
        lo, hi = self.search_range
        if list(self.levels) != sorted(set(self.levels)):
            raise ValueError(f"levels {list(self.levels)} must be distinct and increasing")
        if self.levels[0] < lo or self.levels[-1] > hi:
            raise ValueError(f"levels {list(self.levels)} must lie inside search_range "
                             f"[{lo:g}, {hi:g}]")
        return self


class SpreadTest(_Strict):
    """Vibrating-spreading validation: stalk clumps + residues, vibrating box, baffle, belt.

    Paper section 3 / Table 12. Lengths in m, times in s. Every dimension the paper does not give
    is a documented choice of the case file.
    """

    stalk: str = Field("stalk", description="material of the stalk clumps")
    residue: str = Field("residue", description="material of the residue spheres")
    wall: str = Field("steel", description="material of box, baffle, belt and frame")
    total_mass: PositiveFloat = Field(4.0, description="mixture mass per run, kg")
    stalk_mass_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.9781
    stalk_sphere_diameter: PositiveFloat = Field(0.010, description="clump sphere diameter, m")
    stalk_classes: tuple[StalkClass, ...] = Field(min_length=1)
    residue_sizes: tuple[SizeClass, ...] = Field(min_length=1)
    size_scales: tuple[Annotated[float, Field(gt=0.5, lt=1.5)], ...] = Field(
        (0.9, 1.0, 1.1), min_length=1,
        description="discrete size factors standing in for the uniform 0.9–1.1 scaling")
    factory_size: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = Field(
        (0.70, 0.70, 0.70), description="particle factory x, y, z extent, m")
    factory_gap: NonNegativeFloat = Field(0.05, description="factory bottom above box floor, m")
    box_size: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = Field(
        (0.75, 1.0, 0.45), description="vibrating box inner length (x), width (y), wall height, m")
    floor_height: PositiveFloat = Field(0.15, description="box floor above the belt, m")
    baffle_length: PositiveFloat = Field(0.25, description="baffle plate length, m")
    baffle_side_height: PositiveFloat = Field(0.10, description="baffle side walls, m")
    gate_length: NonNegativeFloat = Field(
        0.0, description="throttling gate plate length, m (0 = no gate, open chute outlet)")
    gate_hinge_height: PositiveFloat = Field(
        0.13, description="gate hinge above the box floor at the outlet lip, m; the gap under "
                          "the gate's lower edge is gate_hinge_height − gate_length·sin(angle)")
    chute_angle_deg: Annotated[float, Field(gt=0, lt=60)] | None = Field(
        None, description="outlet chute (the plate hinged at the lip, baffle_length long) slope "
                          "below horizontal, degrees; None = the condition's baffle angle")
    gate_gap: NonNegativeFloat = Field(
        0.0, description="metering gate: gap between the box floor and the lower edge of a "
                         "vertical gate plate spanning the box width, m (0 = no metering gate)")
    trough_length: NonNegativeFloat = Field(
        0.0, description="length of vibrating trough floor between the metering gate and the "
                         "outlet lip, m (the hopper is the box length behind it)")
    vibration_amplitude: PositiveFloat = Field(0.002, description="amplitude along the stroke, m")
    vibration_angle_deg: Annotated[float, Field(ge=0, le=90)] = Field(
        30.0, description="stroke direction above horizontal, towards the outlet, degrees")
    belt_speed: PositiveFloat = Field(0.060, description="conveyor surface speed, m/s")
    belt_start: float = Field(-0.05, description="belt start x (box outlet lip at x = 0), m")
    belt_length: PositiveFloat = 1.2
    skirt_height: PositiveFloat = Field(0.12, description="belt side skirts, m")
    fill_time: PositiveFloat = Field(1.0, description="insertion + settling, box at rest, s")
    max_vibration_time: PositiveFloat = Field(12.0, description="vibration stops at the latest, s")
    min_vibration_time: NonNegativeFloat = 1.0
    typical_vibration_time: PositiveFloat | None = Field(
        None, description="measured mean vibration time until the box is empty, s: `cotcal "
                          "plan`'s expected cost (the cap max_vibration_time gives its bound)")
    empty_stalk_fraction: Fraction = Field(
        0.02, description="vibration stops once the box + baffle hold less than this share of "
                          "the stalk mass and no residue")
    check_interval: PositiveFloat = Field(0.5, description="s between emptiness checks")
    settle_time: NonNegativeFloat = Field(0.3, description="vibration off, belt on, s")
    stalk_youngs_modulus_scale: Annotated[float, Field(gt=0, le=1)] = Field(
        1.0, description="opt-in factor on the stalk E for cost (1 = the paper's 1.86 GPa)")
    timestep_fraction: Fraction = Field(0.2, description="dt over the smallest Rayleigh time")
    rolling_model: Literal["cdt", "epsd", "epsd2", "epsd3"] = "epsd2"
    gravity: PositiveFloat = 9.81
    neighbor_skin: PositiveFloat = Field(0.005, description="neighbor skin, m")
    replicates: Annotated[int, Field(ge=1)] = 3
    seed: Annotated[int, Field(ge=1)] = Field(20260, description="base of the per-run seeds")
    target_half_width_pct: PositiveFloat = Field(
        3.0, description="replicate sizing: the 95 % half-width, in points of η, that the mean of "
                         "each condition and each effect should reach (summary.json `power`)")
    mean_error_tolerance_pct: PositiveFloat = Field(
        5.0, description="validation: the mean relative error of η over the conditions vs the "
                         "bench must not exceed this, % (the paper's level)")
    paper_mean_relative_error_pct: Annotated[float, Field(ge=0)] | None = Field(
        None, description="the paper's own mean relative error of its EDEM η vs the bench, %, "
                          "for comparison only (report)")
    paper_mean_relative_error_source: str = Field(
        "", description="where paper_mean_relative_error_pct comes from, e.g. 'paper Table 12'")
    visible_threshold: Fraction = Field(
        0.5, description="share of its disc a residue must show from above to count as exposed")
    pixel: PositiveFloat = Field(0.0025, description="top-view pixel edge, m")
    dump_interval: PositiveFloat = Field(2.0, description="s between dumps (plus the final)")
    series_interval: PositiveFloat = Field(
        0.5, description="s between frames of the ParaView series (one run)")
    timeout_s: PositiveFloat | None = Field(
        None, description="per-run timeout, s (default: [liggghts] timeout_s)")
    conditions: tuple[SpreadCondition, ...] = Field(min_length=1)
    sensitivity: SpreadSensitivity | None = Field(
        None, description="full mode only: wrong parameter sets run at one condition")
    modulus_check: SpreadModulusCheck | None = Field(
        None, description="full mode only: one condition at a stiffer stalk modulus")
    identification: SpreadIdentification | None = Field(
        None, description="the one machine unknown identified on one condition before the "
                          "other conditions are predicted")
    second_value: SpreadSensitivity | None = Field(
        None, description="full mode only: the most influential other unknown at a second "
                          "defensible value (variants of [tests.spread] keys), at one condition")

    @model_validator(mode="after")
    def _consistent(self) -> SpreadTest:
        for label, items in (("stalk_classes", self.stalk_classes),
                             ("residue_sizes", self.residue_sizes)):
            total = sum(s.mass_fraction for s in items)
            if abs(total - 1.0) > 2e-3:
                raise ValueError(f"mass fractions of `{label}` add up to {total:.4f}, expected 1")
        fx, fy, _ = self.factory_size
        lx, ly, _ = self.box_size
        if fx > lx or fy > ly:
            raise ValueError(f"factory {fx} x {fy} m does not fit over the box {lx} x {ly} m")
        if self.belt_start > self.baffle_length * 0.5:
            raise ValueError("belt_start must lie under the baffle (x < baffle tip)")
        big = max(r.diameter for r in self.residue_sizes) * max(self.size_scales)  # largest residue
        if self.gate_length > 0:
            if self.gate_length + fx > lx:
                raise ValueError(f"gate ({self.gate_length} m) + factory ({fx} m) do not fit in "
                                 f"the box length {lx} m (the factory sits behind the gate)")
            for c in self.conditions:
                gap = self.gate_hinge_height - self.gate_length * math.sin(
                    math.radians(c.baffle_angle_deg))
                if gap <= big:
                    raise ValueError(f"{c.name}: gate gap {gap:.3f} m does not pass the largest "
                                     f"residue ({big:.3f} m)")
        if self.gate_gap > 0:
            if self.gate_length > 0:
                raise ValueError("choose one gate: the vertical metering gate (gate_gap) or the "
                                 "inclined throttling gate (gate_length), not both")
            if self.trough_length + fx > lx:
                raise ValueError(f"trough ({self.trough_length} m) + factory ({fx} m) do not fit "
                                 f"in the box length {lx} m (the factory sits over the hopper, "
                                 "behind the metering gate)")
            if self.gate_gap <= big:
                raise ValueError(f"gate_gap {self.gate_gap:.3f} m does not pass the largest "
                                 f"residue ({big:.3f} m)")
        names = [c.name for c in self.conditions]
        if len(set(names)) != len(names):
            raise ValueError(f"condition names must be unique, found {names}")
        for label, check in (("sensitivity", self.sensitivity),
                             ("modulus_check", self.modulus_check),
                             ("identification", self.identification),
                             ("second_value", self.second_value)):
            if check is not None and check.condition not in names:
                raise ValueError(f"{label}.condition `{check.condition}` is not a condition; "
                                 f"expected one of {', '.join(names)}")
        ident = self.identification
        if ident is not None:
            fields = type(self).model_fields
            if ident.parameter not in fields or fields[ident.parameter].annotation is not float:
                raise ValueError(f"identification.parameter `{ident.parameter}` is not a numeric "
                                 "[tests.spread] key (e.g. gate_hinge_height)")
        if self.sensitivity is not None:
            variant_names = [v.name for v in self.sensitivity.variants]
            if len(set(variant_names)) != len(variant_names) or "case" in variant_names:
                raise ValueError(f"sensitivity variant names must be unique and not `case`, "
                                 f"found {variant_names}")
        return self
