"""Registry of virtual tests: name → module with ``NAME``, ``RESPONSES``, ``measure()``.

Besides the built-in tests, a case file can define its own (``[tests.custom.<name>]``,
:mod:`cotcal.vtests.custom`): they are found by name (``<name>`` or ``custom.<name>``) in the
case, and by their point's test name ``custom.<name>`` alone when a run is measured.
"""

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
CUSTOM_PREFIX = "custom."


def custom_name(name: str, case=None) -> str | None:
    """The case-defined test ``name`` refers to (without ``custom.``), or None."""
    if name in TESTS:
        return None
    bare = name.removeprefix(CUSTOM_PREFIX)
    if case is not None and bare in case.tests.custom:
        return bare
    return bare if name.startswith(CUSTOM_PREFIX) and case is None else None


def get_test(name: str, case=None) -> ModuleType:
    """The module of a built-in test, or the adapter of one of ``case``'s own tests."""
    if name in TESTS:
        return importlib.import_module(TESTS[name])
    bare = custom_name(name, case)
    if bare is not None:
        from cotcal.vtests.custom import CaseDefinedTest

        return CaseDefinedTest(bare)  # type: ignore[return-value]
    own = sorted(case.tests.custom) if case is not None else []
    extra = f"; this case's own: {', '.join(own)}" if own else ""
    raise ConfigError(f"unknown virtual test {name!r}; available: {', '.join(sorted(TESTS))}{extra}")
