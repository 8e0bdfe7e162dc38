"""The whole case: its sections, the cross-checks between them, and its path and hash."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from cotcal.config.base import PositiveFloat, _Strict
from cotcal.config.calibration import Calibration, check_calibration_references
from cotcal.config.custom import CustomTest, check_custom_references
from cotcal.config.materials import Material, PairProperties
from cotcal.config.repose import ReposeTest
from cotcal.config.spread import SpreadTest
from cotcal.config.sweeps import DropTest, InclineTest, RollTest
from cotcal.errors import ConfigError


class ReferenceValue(_Strict):
    """A published result to show beside cotcal's (``[reference.<test>.<setup>]``): report only."""

    calibrated: Annotated[float, Field(ge=0, strict=True, allow_inf_nan=False, description=(
        "the published calibrated parameter (restitution, friction, …), ≥ 0"))] | None = None
    verification: Annotated[float, Field(gt=0, strict=True, allow_inf_nan=False, description=(
        "the published verification response, in the test's response unit (mm, °), > 0"))] | None = None
    verification_error_pct: Annotated[float, Field(ge=0, strict=True, allow_inf_nan=False, description=(
        "the published relative error of the verification, %, ≥ 0"))] | None = None
    source: str = Field("", description="where the values come from, e.g. 'paper 2.4.1, Eq. (7)'")


class Tests(_Strict):
    drop: DropTest | None = None
    incline: InclineTest | None = None
    roll: RollTest | None = None
    repose: ReposeTest | None = None
    spread: SpreadTest | None = None
    #: case-defined tests, ``[tests.custom.<name>]`` (:mod:`cotcal.config.custom`)
    custom: dict[str, CustomTest] = {}


class LiggghtsSettings(_Strict):
    executable: str = "liggghts"
    timeout_s: PositiveFloat = 3600.0
    mpi_ranks: Annotated[int, Field(ge=1)] = 1


class CaseInfo(_Strict):
    name: str
    description: str = ""
    source: str = ""


def _tests_with_setups(case: Case) -> list[str]:
    return [name for name in Tests.model_fields if getattr(getattr(case.tests, name), "setups", None)]


# tests whose section names materials directly (single-pair tests name them per setup)
_MATERIAL_ROLES = {"repose": ("material", "plate", "funnel_material"), "spread": ("stalk", "residue", "wall")}


class Case(_Strict):
    """A whole case file: material system, pair properties and virtual tests."""

    case: CaseInfo
    liggghts: LiggghtsSettings = LiggghtsSettings()
    materials: dict[str, Material] = Field(min_length=1)
    pairs: dict[str, PairProperties] = {}
    tests: Tests = Tests()
    # published values to compare with, per test and setup (report only; never used to compute)
    reference: dict[str, dict[str, ReferenceValue]] = {}
    #: calibrations the case declares, ``[calibration.<name>]`` (:mod:`cotcal.config.calibration`)
    calibration: dict[str, Calibration] = {}

    @model_validator(mode="after")
    def _references_exist(self) -> Case:
        for key in self.pairs:
            names = key.split("-")
            if len(names) != 2 or any(n not in self.materials for n in names):
                raise ValueError(
                    f"pair key {key!r} must be 'MATERIAL-MATERIAL' with materials from "
                    f"[materials] ({', '.join(self.materials)})"
                )
        for test_name in ("drop", "incline", "roll"):
            test = getattr(self.tests, test_name)
            for setup in test.setups if test else ():
                for role in ("specimen", "plate"):
                    name = getattr(setup, role)
                    if name not in self.materials:
                        raise ValueError(
                            f"{test_name} setup {setup.name!r}: {role} {name!r} is not a material "
                            f"(known: {', '.join(self.materials)})"
                        )
        for test_name, setups in self.reference.items():
            test = getattr(self.tests, test_name, None) if test_name in Tests.model_fields else None
            if test is None:
                raise ValueError(f"[reference.{test_name}] names no virtual test of this case "
                                 f"(tests with setups: {', '.join(_tests_with_setups(self)) or 'none'})")
            known = [s.name for s in getattr(test, "setups", ())]
            for setup in setups:
                if setup not in known:
                    raise ValueError(f"[reference.{test_name}.{setup}]: no setup {setup!r} in "
                                     f"[tests.{test_name}] (setups: {', '.join(known) or 'none'})")
        check_custom_references(self.tests.custom, self.materials, self.pairs)
        check_calibration_references(self)
        for test_name, roles in _MATERIAL_ROLES.items():
            test = getattr(self.tests, test_name)
            for role in roles if test else ():
                name = getattr(test, role)
                if name not in self.materials:
                    raise ValueError(f"tests.{test_name}.{role} = {name!r} is not a material "
                                     f"(known: {', '.join(self.materials)})")
        return self

    def section(self, test_name: str):
        """The ``[tests.<test_name>]`` section, or a ConfigError saying it is missing."""
        test = getattr(self.tests, test_name, None)
        if test is None:
            raise ConfigError(f"{case_path(self)}: the case has no [tests.{test_name}] section; "
                              "add one (cases/cotton.toml has an example)")
        return test

    def pair(self, a: str, b: str) -> PairProperties:
        """Contact properties of the unordered pair (a, b)."""
        for key in (f"{a}-{b}", f"{b}-{a}"):
            if key in self.pairs:
                return self.pairs[key]
        raise ConfigError(
            f"{self.case.name}: no [pairs.\"{a}-{b}\"] section; add one with at least `restitution`"
        )


def case_path(case: Case) -> str:
    return getattr(case, "_path", "<case>")


def case_hash(case: Case) -> str:
    """SHA-1 of the validated case content (with overrides), for provenance."""
    return getattr(case, "_hash", "")
