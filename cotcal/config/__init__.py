"""Case files: load ``cases/*.toml``, apply ``--set`` overrides, validate once, at the edge.

Every value is SI (m, kg, s, Pa, J/m³). Validation errors become one :class:`ConfigError`
paragraph that names the file, the dotted key, what was found, what was expected and how to fix
it — never a traceback.
"""

from cotcal.config.base import Fraction, NonNegativeFloat, PositiveFloat
from cotcal.config.calibration import Calibration, CalibrationTarget
from cotcal.config.case import (
    Case,
    CaseInfo,
    LiggghtsSettings,
    ReferenceValue,
    Tests,
    case_hash,
    case_path,
)
from cotcal.config.custom import CustomTest, ResponseSpec
from cotcal.config.loading import (
    calibrated_overrides,
    case_at,
    case_with,
    load_case,
    parse_overrides,
    resolve_executable,
)
from cotcal.config.materials import Material, PairProperties, SizeClass
from cotcal.config.repose import ReposeFactors, ReposeTest
from cotcal.config.spread import (
    SpreadCondition,
    SpreadIdentification,
    SpreadModulusCheck,
    SpreadSensitivity,
    SpreadTest,
    SpreadVariant,
    StalkClass,
)
from cotcal.config.sweeps import DropSetup, DropTest, InclineSetup, InclineTest, RollSetup, RollTest

__all__ = [
    "Calibration", "CalibrationTarget", "Case", "CaseInfo", "CustomTest", "DropSetup", "DropTest",
    "Fraction", "InclineSetup",
    "InclineTest", "ResponseSpec",
    "LiggghtsSettings", "Material", "NonNegativeFloat", "PairProperties", "PositiveFloat",
    "ReferenceValue", "ReposeFactors", "ReposeTest", "RollSetup", "RollTest", "SizeClass",
    "SpreadCondition", "SpreadIdentification", "SpreadModulusCheck", "SpreadSensitivity",
    "SpreadTest", "SpreadVariant", "StalkClass", "Tests", "calibrated_overrides", "case_at",
    "case_hash",
    "case_path", "case_with", "load_case", "parse_overrides", "resolve_executable",
]
