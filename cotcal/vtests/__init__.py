"""Registry of virtual tests: name → module with ``NAME``, ``RESPONSES``, ``measure()``."""

from __future__ import annotations

import importlib
from types import ModuleType

from cotcal.errors import ConfigError

TESTS = {
    "drop": "cotcal.vtests.drop",
    "incline": "cotcal.vtests.incline",
    "roll": "cotcal.vtests.roll",
    "repose": "cotcal.vtests.repose",
    "spread": "cotcal.vtests.spread",
}


def get_test(name: str) -> ModuleType:
    try:
        return importlib.import_module(TESTS[name])
    except KeyError:
        raise ConfigError(
            f"unknown virtual test {name!r}; available: {', '.join(sorted(TESTS))}"
        ) from None
