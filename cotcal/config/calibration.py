"""Schema of a calibration declared in the case file, ``[calibration.<name>]`` (issue #24, item 1):
factors are any case keys ``--set`` accepts, each with a range; targets are responses of the
case's tests (case-defined ``[tests.custom.<name>]`` or the built-in repose test), each with its
measured value, tolerance and source. ``cotcal calibrate case CASE NAME`` runs it
(:mod:`cotcal.calibrate.multi`).

```toml
[calibration.frictions]
description = "seed-seed frictions from the lifting-cylinder angle and the poured density"
replicates = 3              # runs (seeds) per design point, >= 2: they measure the scatter
max_runs = 150              # evaluations: one seed at one point, a run of every target's test
[calibration.frictions.factors]      # dotted case key (as for --set) = [LOW, HIGH]
"pairs.sesbania-sesbania.static_friction" = [0.2, 0.8]
"pairs.sesbania-sesbania.rolling_friction" = [0.02, 0.30]
[calibration.frictions.targets.angle]
test = "lifting_cylinder"   # a [tests.custom.<name>], or "repose"
response = "angle_deg"      # one of that test's responses
value = 24.4                # measured, in the response's unit
tolerance = 1.0             # accepted |mean - value|, same unit (or tolerance_pct = 4)
source = "bench, 5 lifts, lab notebook p. 12"
```

Every key is checked when the case is loaded: the factor keys name numbers of this case and each
end of a range passes the case's own checks (:func:`check_calibration_ranges`); targets name a
test and one of its responses (:func:`check_calibration_references`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import Field, field_validator, model_validator

from cotcal.config.base import NonNegativeFloat, PositiveFloat, _Strict
from cotcal.config.custom import NAME_PATTERN
from cotcal.errors import ConfigError

#: Top-level sections a factor key may not start with: they are not model inputs.
NOT_FACTORS = ("case", "liggghts", "calibration", "reference")
#: Built-in tests a target may name (the sweeps calibrate one factor per setup on their own).
BUILT_IN_TARGETS = {"repose": "repose_angle_deg"}
#: Responses a built-in test gives only when one of its keys asks for them: key, and its hint.
OPTIONAL_TARGETS = {("repose", "discharge_time_s"): "discharge_interval",
                    ("repose", "discharge_rate_g_s"): "discharge_interval"}


class CalibrationTarget(_Strict):
    """One measured response the calibration must reproduce."""

    test: str = Field(description="a case-defined test ([tests.custom.<name>]) or 'repose'")
    response: str = Field(description="one of the test's responses (its result column)")
    value: Annotated[float, Field(allow_inf_nan=False)] = Field(
        description="the measured value, in the response's unit")
    tolerance: PositiveFloat | None = Field(
        None, description="accepted |simulated mean - value|, in the response's unit")
    tolerance_pct: PositiveFloat | None = Field(
        None, description="the same as a percentage of |value| (give one of the two)")
    value_sd: NonNegativeFloat = Field(
        0.0, description="standard error of the measured value (0: exact); widens the family")
    source: str = Field(min_length=1, description="where the measured value comes from")

    @model_validator(mode="after")
    def _one_tolerance(self) -> CalibrationTarget:
        if (self.tolerance is None) == (self.tolerance_pct is None):
            raise ValueError("give exactly one of `tolerance` (absolute, in the response's unit) "
                             "and `tolerance_pct` (% of |value|)")
        if self.tolerance_pct is not None and self.value == 0:
            raise ValueError("`tolerance_pct` of a value of 0 is 0: give `tolerance` instead")
        return self

    @property
    def band(self) -> float:
        """The accepted absolute error, in the response's unit."""
        if self.tolerance is not None:
            return float(self.tolerance)
        return float(self.tolerance_pct) / 100 * abs(self.value)

    @property
    def test_name(self) -> str:
        return self.test.removeprefix("custom.")


class Calibration(_Strict):
    """A calibration of the case: factors with ranges, targets, and the sequential budget."""

    description: str = ""
    factors: dict[str, tuple[float, float]] = Field(
        min_length=1, description="dotted case key (as for --set) = [LOW, HIGH], LOW < HIGH")
    targets: dict[str, CalibrationTarget] = Field(
        min_length=1, description="name = {test, response, value, tolerance, source}")
    replicates: Annotated[int, Field(ge=2, le=100)] = Field(
        3, description="runs (seeds) per design point; >= 2, they measure the scatter")
    max_runs: Annotated[int, Field(ge=8)] = Field(
        200, description="budget in evaluations (design points × replicates, verification "
                         "included); each evaluation runs every target's test once")
    n_initial: Annotated[int, Field(ge=4)] | None = Field(
        None, description="points of the space-filling start [default: 4 per factor + 2]")
    batch_size: Annotated[int, Field(ge=1, le=20)] = 2
    verify_chunk: Annotated[int, Field(ge=2)] = Field(
        6, description="runs of a verification's first look (it then sizes itself)")
    max_verify: Annotated[int, Field(ge=2)] = Field(
        300, description="most runs one verification may take")
    confidence: Annotated[float, Field(gt=0.5, lt=1.0)] = Field(
        0.95, description="confidence of the verification's intervals")

    @field_validator("factors")
    @classmethod
    def _ranges(cls, factors: dict) -> dict:
        for key, (lo, hi) in factors.items():
            if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
                raise ValueError(f"factor {key!r} = {[lo, hi]}: expected [LOW, HIGH] with LOW < HIGH "
                                 "(a factor held fixed is simply the case's own value: leave it out)")
            if key.split(".")[0] in NOT_FACTORS:
                raise ValueError(f"factor {key!r}: [{key.split('.')[0]}] holds no model input; "
                                 "factors are material, pair or test keys (e.g. "
                                 "pairs.A-B.static_friction)")
        return factors

    @property
    def initial_points(self) -> int:
        return self.n_initial or 4 * len(self.factors) + 2

    def test_names(self) -> list[str]:
        """The tests a design point runs, once each, in the targets' order."""
        return list(dict.fromkeys(t.test_name for t in self.targets.values()))


def _orient(node: Any, part: str) -> str:
    if isinstance(node, dict) and part not in node and "-" in part:
        a, _, b = part.partition("-")
        if f"{b}-{a}" in node:
            return f"{b}-{a}"
    return part


def case_value(data: dict, key: str) -> Any:
    """The value at dotted ``key`` of a case's data (pairs in either order), KeyError if none."""
    node: Any = data
    for part in key.split("."):
        if isinstance(node, list):
            node = node[int(part)] if part.isdigit() and int(part) < len(node) else None
        elif isinstance(node, dict):
            node = node.get(_orient(node, part))
        else:
            node = None
        if node is None:
            raise KeyError(part)
    return node


def check_calibration_references(case) -> None:
    """Whole-case checks of ``[calibration.*]``: factor keys name numbers of the case, targets name
    a test of the case and one of its responses (ValueError naming the key)."""
    data = case.model_dump(mode="python")
    for name, calibration in case.calibration.items():
        where = f"calibration.{name}"
        if not NAME_PATTERN.match(name):
            raise ValueError(f"[{where}]: name {name!r} must start with a letter and use letters, "
                             "digits, _ or -")
        for key in calibration.factors:
            try:
                value = case_value(data, key)
            except (KeyError, ValueError):
                raise ValueError(f"{where}.factors: {key!r} names no value of this case (a factor "
                                 "is a dotted key as `--set` takes it, e.g. "
                                 "pairs.A-B.static_friction or tests.custom.T.values.K, and the "
                                 "case must give it a value)") from None
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{where}.factors: {key!r} is {value!r}, not a number; a factor "
                                 "must be a numeric case key")
        for target_name, target in calibration.targets.items():
            at = f"{where}.targets.{target_name}"
            test = target.test_name
            if test in BUILT_IN_TARGETS:
                if getattr(case.tests, test) is None:
                    raise ValueError(f"{at}.test = {target.test!r}: the case has no [tests.{test}]")
                known: tuple[str, ...] = (BUILT_IN_TARGETS[test],)
                key = OPTIONAL_TARGETS.get((test, target.response))
                if key is not None:
                    if getattr(getattr(case.tests, test), key) is None:
                        raise ValueError(f"{at}.response = {target.response!r}: [tests.{test}] "
                                         f"gives it only with `{key}` set (e.g. {key} = 0.005)")
                    known += (target.response,)
            elif test in case.tests.custom:
                known = tuple(case.tests.custom[test].responses)
            else:
                own = ", ".join(case.tests.custom) or "none"
                raise ValueError(f"{at}.test = {target.test!r}: expected one of the case's own tests "
                                 f"([tests.custom.<name>]: {own}) or {', '.join(BUILT_IN_TARGETS)} "
                                 "(the sweep tests drop, incline, roll and spread calibrate one "
                                 "factor per setup with `cotcal run`)")
            if target.response not in known:
                raise ValueError(f"{at}.response = {target.response!r}: test {test!r} has no such "
                                 f"response (its responses: {', '.join(known)})")


def check_calibration_ranges(case, path, variant) -> None:
    """Each end of each factor's range passes the case's own checks (``variant(case, overrides,
    source)`` builds and validates the case at those values): ConfigError naming file and key."""
    for name, calibration in case.calibration.items():
        for key, (lo, hi) in calibration.factors.items():
            for end in (lo, hi):
                source = f"{path}: calibration.{name}.factors.{key!r} = {[lo, hi]}: at {end:g}"
                try:
                    variant(case, {key: end}, source=source)
                except ConfigError as err:
                    raise ConfigError(f"{err} Narrow the range to values the case accepts.") from None
