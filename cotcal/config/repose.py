"""Schema of the funnel angle-of-repose test and its calibration design (paper section 2.5)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from cotcal.config.base import Fraction, NonNegativeFloat, PositiveFloat, _ordered_range, _Strict
from cotcal.config.materials import SizeClass


class ReposeFactors(_Strict):
    """Design ranges of the particle–particle factors X1–X4 (paper Table 7 analog), natural units.

    A range with LOW = HIGH holds that factor fixed (e.g. no cohesion for a dry seed: ``[0, 0]``);
    ``--strategy sequential`` searches the others only, the paper strategy needs all four."""

    restitution: tuple[Annotated[float, Field(gt=0, le=1)], Annotated[float, Field(gt=0, le=1)]] = (
        0.15, 0.75)
    rolling_friction: tuple[NonNegativeFloat, NonNegativeFloat] = (0.10, 0.20)
    static_friction: tuple[NonNegativeFloat, NonNegativeFloat] = (0.44, 1.16)
    cohesion_energy_density: tuple[NonNegativeFloat, NonNegativeFloat] = Field(
        (0.0, 1400.0), description="LIGGGHTS SJKR k range, J/m³")

    @field_validator("restitution", "rolling_friction", "static_friction",
                     "cohesion_energy_density")
    @classmethod
    def _ordered_or_fixed(cls, value: tuple[float, float]) -> tuple[float, float]:
        if not value[0] <= value[1]:
            raise ValueError(f"needs LOW <= HIGH (LOW = HIGH holds the factor fixed), found "
                             f"{list(value)}")
        return value

    def fixed(self) -> dict[str, float]:
        """Factors held at one value (LOW = HIGH): the sequential strategy does not search them."""
        return {f: lo for f in type(self).model_fields
                for lo, hi in [getattr(self, f)] if lo == hi}


class ReposeTest(_Strict):
    """Funnel angle-of-repose test with SJKR cohesion and its calibration (paper section 2.5)."""

    material: str = Field("residue", description="material of the poured particles")
    plate: str = Field("steel", description="material of the base plate")
    funnel_material: str = "steel"
    sizes: tuple[SizeClass, ...] = Field(min_length=1, description="size classes of the sample")
    sample_mass: PositiveFloat = Field(0.030, description="mass poured, kg")
    outlet_diameter: PositiveFloat = Field(0.120, description="funnel outlet aperture, m")
    cone_half_angle_deg: Annotated[float, Field(ge=0, lt=80)] = 30.0
    funnel_height: PositiveFloat = 0.150
    outlet_height: PositiveFloat = Field(0.200, description="outlet plane above the plate, m")
    plate_size: tuple[PositiveFloat, PositiveFloat] = (0.6, 0.6)
    pour_interval: NonNegativeFloat = Field(
        0.0, description="s between single-particle releases; 0 = the whole sample at once")
    rolling_model: Literal["cdt", "epsd", "epsd2", "epsd3"] = "epsd2"
    rolling_damping: NonNegativeFloat = 0.0
    timestep_fraction: Fraction = 0.05
    gravity: PositiveFloat = 9.81
    settle_speed: PositiveFloat = Field(0.005, description="max particle speed of a settled heap")
    settle_hold: PositiveFloat = Field(0.5, description="s the speed must stay below it")
    check_interval: PositiveFloat = Field(0.05, description="s between settle checks")
    discharge_interval: PositiveFloat | None = Field(
        None, description="s between counts of the particles still above the outlet, which give "
        "the responses discharge_time_s (95 % out) and discharge_rate_g_s (80 % -> 20 % left); "
        "unset: not counted (the deck as before)")
    max_time: PositiveFloat = Field(10.0, description="s of simulated time at most")
    n_views: Annotated[int, Field(ge=1)] = 8
    audit_images: bool = Field(True, description="write audit.png for some runs (audit_every)")
    audit_every: Annotated[int, Field(ge=1)] = Field(
        8, description="one run in N draws its audit.png (seed index a multiple of N; 1 = every "
        "run; ~12 ms each); any run's can be drawn later: cotcal measure repose RUN_DIR/final.dump --plot audit.png")
    flank: tuple[Annotated[float, Field(ge=0, le=1)], Annotated[float, Field(ge=0, le=1)]] = (
        0.2, 0.8)
    target_angle_deg: Annotated[float, Field(gt=0, lt=90)] = 47.46
    target_source: str = ""
    replicates: Annotated[int, Field(ge=1)] = 10
    verify_replicates: Annotated[int, Field(ge=1)] | None = None
    factors: ReposeFactors = ReposeFactors()
    screen_cohesion: tuple[NonNegativeFloat, ...] = Field(
        (0.0, 350.0, 700.0, 1050.0, 1400.0), min_length=2)
    ascent_steps: Annotated[int, Field(ge=2)] = 10
    center_points: Annotated[int, Field(ge=1)] = 5
    soft_overlap_ratio: Fraction = Field(
        0.20, description="per-sphere resting δ/R above which cotcal warns")
    max_overlap_ratio: Fraction = Field(
        0.30, description="per-sphere resting δ/R above which a cohesion value is refused")
    edem_reading: Literal["3pi", "1.5pi"] = "3pi"
    confidence: Annotated[float, Field(gt=0, lt=1)] = 0.95
    precision_deg: PositiveFloat = Field(
        1.0, description="half-width of the confidence interval for the replicate count, deg")
    tolerance_pct: PositiveFloat = Field(
        3.0, description="verification tolerance, % of the target (the issue's acceptance)")
    verify_from_noise: bool = Field(
        True, description="raise the verification runs to what the noise floor needs for a "
                          "confidence interval of ± tolerance_pct (capped)")
    verify_precision_pct: PositiveFloat | None = Field(
        None, description="half-width of the verification's confidence interval the noise floor "
                          "sizes its runs for, % of the target (default: tolerance_pct / 2)")
    max_verify_replicates: Annotated[int, Field(ge=1)] = 1000
    sequential_replicates: Annotated[int, Field(ge=2)] = Field(
        8, description="--strategy sequential: runs per design point (they measure the scatter; "
                       "2 suffice for a quiet heap)")
    sequential_max_runs: Annotated[int, Field(ge=8)] = Field(
        3000, description="--strategy sequential: run budget (default of --max-runs)")

    @field_validator("flank")
    @classmethod
    def _flank_order(cls, value: tuple[float, float]) -> tuple[float, float]:
        return _ordered_range(value)

    @model_validator(mode="after")
    def _consistent(self) -> ReposeTest:
        total = sum(s.mass_fraction for s in self.sizes)
        if abs(total - 1.0) > 1e-3:
            raise ValueError(f"mass fractions of `sizes` add up to {total:.4f}, expected 1")
        if self.soft_overlap_ratio > self.max_overlap_ratio:
            raise ValueError("soft_overlap_ratio must not exceed max_overlap_ratio")
        return self
